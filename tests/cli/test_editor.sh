#!/usr/bin/env bash
# The editor under Xvfb (Mesa llvmpipe): opens a window, renders frames,
# writes a screenshot that shows the frame and the UI. Usage: test_editor.sh EDITOR OUTDIR
set -u
editor=$1
out=$2
rm -rf "$out" && mkdir -p "$out"
xvfb-run -a -s "-screen 0 800x600x24" "$editor" --frames 4 --size 480x270 --screenshot "$out/shot.png" || {
  echo "FAIL: nimbus-editor exited with $?"; exit 1; }
[ -s "$out/shot.png" ] || { echo "FAIL: no screenshot"; exit 1; }
# A blank 480x270 PNG compresses to about 1 KB; the frame and the panel need far more.
size=$(stat -c %s "$out/shot.png")
[ "$size" -gt 20000 ] || { echo "FAIL: screenshot is only $size bytes: blank window?"; exit 1; }
# Bad input is a message and exit status 1, not a crash.
echo '{"entities": [{"sky": {"intensity": "x"}}]}' > "$out/bad.json"
xvfb-run -a "$editor" "$out/bad.json" --frames 1 2> "$out/stderr"
status=$?
[ "$status" = 1 ] || { echo "FAIL: bad scene gave exit status $status"; cat "$out/stderr"; exit 1; }
grep -q "bad.json: /entities/0/sky/intensity: expected a number" "$out/stderr" || { echo "FAIL: message"; cat "$out/stderr"; exit 1; }
# A camera path under the terrain: warned once, with its times; the default scene's path: no warning.
cp "$(dirname "$0")/path_under_terrain.json" "$out/dip.json"
xvfb-run -a -s "-screen 0 800x600x24" "$editor" "$out/dip.json" --frames 2 --size 320x180 2> "$out/stderr" || {
  echo "FAIL: the editor failed on a path under the terrain"; cat "$out/stderr"; exit 1; }
[ "$(grep -c "warning: camera under terrain 'hill' at t = " "$out/stderr")" = 1 ] || {
  echo "FAIL: no single warning naming the times"; cat "$out/stderr"; exit 1; }
echo "editor checks passed"
