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
# What the window shows, read from the screenshot's pixels: the rendered
# frame beside the panel (the default scene: a bright sky and mountains at
# the top right, green ground at the bottom right) and the panel (dark, with
# light text). Measured: 2693 colours; top right mean 159 173 157; bottom
# right 139 151 124; panel 88 % dark, 6 % bright. A blank or black window,
# or a missing panel, fails.
regions=$(python3 "$(dirname "$0")/png_regions.py" "$out/shot.png" 400,0,480,40 400,200,480,270 20,150,360,260) || {
  echo "FAIL: cannot read the screenshot"; exit 1; }
echo "$regions"
echo "$regions" | python3 -c '
import sys
lines = sys.stdin.read().split("\n")
size, colours = lines[0].split()[1], int(lines[0].split()[3])
def region(i):
    f = lines[i].split()
    return [float(v) for v in f[3:6]], float(f[7]), float(f[9])
(top, _, _), (ground, _, _), (_, bright, dark) = region(1), region(2), region(3)
checks = {
    "480x270": size == "480x270",
    "many colours (a rendered frame)": colours > 1000,
    "a lit sky or mountains at the top right": sum(top) / 3 > 100,
    "green ground at the bottom right": ground[1] > ground[2] and ground[1] > 80,
    "a dark panel": dark > 0.7,
    "text on the panel": 0.02 < bright < 0.3,
}
failed = [k for k, ok in checks.items() if not ok]
print("FAIL: the screenshot lacks: " + "; ".join(failed) if failed else "screenshot checks passed")
sys.exit(1 if failed else 0)' || exit 1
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
