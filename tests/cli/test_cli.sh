#!/usr/bin/env bash
# CLI tests: the commands as users run them. Usage: test_cli.sh NIMBUS OUTDIR SOURCEDIR
set -u
nimbus=$1
out=$2
src=$3
rm -rf "$out" && mkdir -p "$out"
failures=0
fail() { echo "FAIL: $*"; failures=$((failures + 1)); }
expect_status() {  # expect_status STATUS DESCRIPTION -- command...
  local want=$1 what=$2; shift 3
  "$@" >"$out/stdout" 2>"$out/stderr"
  local got=$?
  [ "$got" = "$want" ] || { fail "$what: exit status $got, expected $want"; cat "$out/stderr"; }
}
expect_stderr() {  # expect_stderr FRAGMENT
  grep -qF -- "$1" "$out/stderr" || { fail "stderr lacks '$1'"; cat "$out/stderr"; }
}

# Help and version.
expect_status 0 "--help" -- "$nimbus" --help
grep -q "render" "$out/stdout" || fail "--help does not list render"
grep -q "edit" "$out/stdout" || fail "--help does not list edit"
expect_status 0 "render --help" -- "$nimbus" render --help
grep -q -- "--frames" "$out/stdout" || fail "render --help does not document --frames"
expect_status 0 "info --help" -- "$nimbus" info --help
expect_status 2 "no subcommand" -- "$nimbus"
# `nimbus edit` is nimbus-editor (when the editor is built beside it).
if [ -x "$(dirname "$nimbus")/nimbus-editor" ]; then
  expect_status 0 "edit --help" -- "$nimbus" edit --help
  grep -q "nimbus-editor" "$out/stdout" || fail "nimbus edit --help does not show the editor's help"
  grep -q -- "--script" "$out/stdout" || fail "nimbus edit --help does not document --script"
fi

# Default scene, one frame, PNG + EXR + timings.
expect_status 0 "render default" -- "$nimbus" render --size 64x36 --out "$out/one.png" --exr --stats
for f in one.png one.exr one.timings.json one.timings.csv; do
  [ -s "$out/$f" ] || fail "render did not write $f"
done
grep -q "render/surfaces/trace" "$out/stdout" || fail "--stats table lacks the surface pass"

# Several frames along the path: a folder of frames and timings.
expect_status 0 "render frames" -- "$nimbus" render --frames 3 --size 32x18 --out "$out/frames" --threads 1
for f in frame_0000.png frame_0001.png frame_0002.png timings.json timings.csv; do
  [ -s "$out/frames/$f" ] || fail "multi-frame render did not write $f"
done
[ "$(wc -l < "$out/frames/timings.csv")" = 4 ] || fail "timings.csv should have a header and 3 rows"
grep -q "render 3/3" "$out/stderr" || fail "no progress lines on a non-terminal"

# A scene file with a camera path file.
cat > "$out/path.json" <<'JSON'
{"format": "nimbus-camera-path", "version": 1, "keyframes": [
  {"time": 0, "position": [0, 2, 8], "lookAt": [0, 0.5, 0]},
  {"time": 1, "position": [4, 2, 6], "lookAt": [0, 0.5, 0]}]}
JSON
cat > "$out/scene.json" <<JSON
{"format": "nimbus-scene", "version": 1, "entities": [
  {"name": "cam", "transform": {"position": [0, 2, 8], "lookAt": [0, 0, 0]}, "camera": {"fov": 45}},
  {"sun": {"elevationDegrees": 40}}, {"sky": {}},
  {"transform": {"scale": 20}, "mesh": {"primitive": "plane", "checker": {"cells": 10}}},
  {"transform": {"position": [0, 0.5, 0]}, "mesh": {"gltf": "$src/content/assets/BoxTextured.gltf"}},
  {"transform": {"position": [0, 1, 0], "scale": [3, 2, 3]}, "homogeneousMedium": {"sigmaT": 0.3, "emission": [0.1, 0.1, 0.1]}}
]}
JSON
expect_status 0 "render scene with path" -- "$nimbus" render "$out/scene.json" --path "$out/path.json" --time 0.5 --size 40x30 --out "$out/scene.png"
[ -s "$out/scene.png" ] || fail "scene render wrote no image"
expect_status 0 "info scene" -- "$nimbus" info "$out/scene.json"
grep -q "homogeneousMedium" "$out/stdout" || fail "info does not list the medium"
grep -q "cameraPath.*not run" "$out/stdout" || fail "info should say the camera path system will not run"
expect_status 0 "info builtins" -- "$nimbus" info --builtins
grep -q "media-overlap" "$out/stdout" || fail "builtins list lacks media-overlap"
expect_status 0 "render builtin" -- "$nimbus" render builtin:media-overlap --size 16x12 --out "$out/b.exr"
# --stats says what the editable actors hold: their voxels, no gradient volume.
expect_status 0 "render live-edit --stats" -- "$nimbus" render builtin:live-edit --time 4 --size 32x24 --stats --out "$out/le.png"
grep -q "held by volumes: .*gradients 0 bytes.*2 actors (2 editable) with 59.1 MB of voxels" "$out/stdout" ||
  fail "--stats does not report the editable actors' bytes"
expect_status 0 "render time-varying --stats" -- "$nimbus" render builtin:time-varying --time 3 --size 32x18 --stats --out "$out/tv.png"
grep -q "held by volumes: .*2 time-varying, their series encoded in" "$out/stdout" ||
  fail "--stats does not report the series' encoding"
# A still camera over playing series (no camera path): --fps spaces the
# frames; --stats reports the T-Buffer; without --fps a note says why the
# frames are all at one time.
expect_status 0 "render multiball --frames --fps" -- "$nimbus" render builtin:multiball --frames 4 --fps 1 --size 48x36 --stats --out "$out/mb"
grep -q "2 T-Buffers holding [0-9.]* [A-Za-z]* (brick timelines [^)]*): 8 series frames" "$out/stdout" || fail "--stats does not report the T-Buffers' frames"
[ "$(md5sum "$out"/mb/frame_0000.png | cut -d' ' -f1)" != "$(md5sum "$out"/mb/frame_0003.png | cut -d' ' -f1)" ] ||
  fail "--fps did not space the frames of a scene without a camera path"
expect_status 0 "render multiball --frames without --fps" -- "$nimbus" render builtin:multiball --frames 2 --size 16x12 --out "$out/mb2"
expect_stderr "the scene has no camera path, so its 2 frames are all at time 0"
expect_status 0 "bench multiball (no camera path)" -- "$nimbus" bench builtin:multiball --frames 2 --runs 1 --warmup 0 --size 16x12 --out "$out/bench/mb.json"
expect_stderr "the scene has no camera path, so its 2 frames are all at time 0 (one frame replayed"
[ -s "$out/b.exr" ] || fail "builtin render wrote no EXR"
# An out-of-core series: written once to its store, reused by the next
# run (with the same frames), streamed under its budget; --stats says where
# it plays, what it holds and what it read.
cat > "$out/ooc.json" <<'JSON'
{"entities": [
  {"name": "camera", "transform": {"position": [0, 0, 0.45]}, "camera": {}},
  {"name": "ball", "volumeActor": {"series": {"procedural": "movingball", "size": 48, "frames": 12,
     "outOfCore": {"folder": "store", "memoryBudgetMB": 1, "spanFrames": 4, "blockMB": 0.1}}, "framesPerSecond": 4}}
]}
JSON
expect_status 0 "render out-of-core (writes the store)" -- "$nimbus" render "$out/ooc.json" --frames 12 --fps 4 --size 32x24 --stats --out "$out/ooc1"
expect_stderr "series store (once for this source)"
grep -q "series streamed from .*store: frame 12 of 12 (span 3 of 3, [0-9]* blocks), holding .* of its 1.0 MB budget" "$out/stdout" ||
  fail "--stats does not report the streamed series"
expect_status 0 "render out-of-core (reuses the store)" -- "$nimbus" render "$out/ooc.json" --frames 12 --fps 4 --size 32x24 --out "$out/ooc2"
expect_stderr "series store reused (12 frames"
for f in "$out"/ooc1/*.png; do
  cmp -s "$f" "$out/ooc2/$(basename "$f")" || fail "the reused store rendered $(basename "$f") differently"
done

# Parts of a run (scheduler array jobs): the shards 0/3, 1/3 and 2/3 write
# exactly the whole run's frames (names and bytes), each part its own
# timings and manifest; merge-timings lists every frame once and refuses
# overlapping parts; a frame range is the same frames too.
expect_status 0 "render whole run" -- "$nimbus" render builtin:multiball --frames 9 --fps 2 --size 48x36 -q --out "$out/whole"
for i in 0 1 2; do
  expect_status 0 "render --shard $i/3" -- "$nimbus" render builtin:multiball --frames 9 --fps 2 --size 48x36 -q --shard $i/3 --out "$out/parts"
done
[ "$(ls "$out"/parts/frame_*.png | wc -l)" = 9 ] || fail "the three shards did not write 9 frames"
for f in "$out"/whole/frame_*.png; do
  cmp -s "$f" "$out/parts/$(basename "$f")" || fail "shard frame $(basename "$f") differs from the whole run's"
done
[ -s "$out/parts/manifest.shard-1-of-3.json" ] && [ -s "$out/parts/timings.shard-2-of-3.json" ] || fail "a shard's manifest or timings is missing"
expect_status 0 "merge-timings" -- "$nimbus" merge-timings "$out/parts/merged.json" "$out"/parts/timings.shard-*.json
expect_stderr "merged 9 frames from 3 files"
python3 -c "import json,sys; f=[x['frame'] for x in json.load(open(sys.argv[1]))['frames']]; sys.exit(f != list(range(9)))" \
  "$out/parts/merged.json" || fail "the merged timings do not list frames 0-8 once each, in order"
expect_status 1 "merge-timings overlapping" -- "$nimbus" merge-timings "$out/parts/m2.json" "$out/parts/timings.shard-0-of-3.json" "$out/parts/timings.shard-0-of-3.json"
expect_stderr "the parts overlap"
expect_status 1 "merge-timings with a part missing" -- "$nimbus" merge-timings "$out/parts/m3.json" "$out/parts/timings.shard-0-of-3.json" "$out/parts/timings.shard-1-of-3.json"
expect_stderr "are in no part"
expect_status 0 "render --frame-range" -- "$nimbus" render builtin:multiball --frames 9 --fps 2 --size 48x36 -q --frame-range 2:5 --out "$out/range"
[ "$(ls "$out"/range/frame_*.png | wc -l)" = 3 ] || fail "--frame-range 2:5 did not write 3 frames"
for n in 0002 0003 0004; do cmp -s "$out/whole/frame_$n.png" "$out/range/frame_$n.png" || fail "range frame $n differs"; done
expect_status 2 "--shard out of range" -- "$nimbus" render builtin:multiball --frames 9 --shard 3/3 --out "$out/bad"
expect_stderr "i must be below n"
expect_status 2 "--frame-range without --frames" -- "$nimbus" render builtin:multiball --frame-range 0:2 --out "$out/bad.png"
# A part that fails writes what it can and names the frames it did not
# write; one killed mid-run leaves its journal, and --resume renders only
# the frames missing, giving the whole run's images.
mkdir -p "$out/failing/frame_0003.png"  # a folder where frame 3 goes: its write fails
expect_status 1 "render a failing part" -- "$nimbus" render builtin:multiball --frames 6 --fps 2 --size 48x36 -q --out "$out/failing"
expect_stderr "frames not written: 3 4 5"
for n in 0000 0001 0002; do cmp -s "$out/whole/frame_$n.png" "$out/failing/frame_$n.png" || fail "the failing part lost frame $n"; done
rmdir "$out/failing/frame_0003.png"
expect_status 0 "resume the failed part" -- "$nimbus" render builtin:multiball --frames 6 --fps 2 --size 48x36 --resume --out "$out/failing"
expect_stderr "3 of this part's 6 frames are written already, 3 to render"
"$nimbus" render builtin:default --frames 12 --size 320x180 -q --out "$out/killwhole" >/dev/null 2>&1 || fail "render the default scene"
"$nimbus" render builtin:default --frames 12 --size 320x180 -q --out "$out/killed" >/dev/null 2>&1 &
pid=$!
for _ in $(seq 1 600); do  # until two frames are journaled (at most 30 s)
  [ "$(grep -c '^frame_' "$out/killed/frames.log" 2>/dev/null)" -ge 2 ] 2>/dev/null && break
  sleep 0.05
done
kill -9 $pid 2>/dev/null; wait $pid 2>/dev/null
done_before=$(grep -c '^frame_' "$out/killed/frames.log")
[ "$done_before" -lt 12 ] || fail "the run was not killed mid-run ($done_before frames journaled)"
expect_status 0 "resume a killed run" -- "$nimbus" render builtin:default --frames 12 --size 320x180 --resume --out "$out/killed"
expect_stderr "of this part's 12 frames are written already"
for f in "$out"/killwhole/frame_*.png; do
  cmp -s "$f" "$out/killed/$(basename "$f")" || fail "the resumed run's $(basename "$f") differs from the uninterrupted run's"
done

# A camera path that dips under a terrain: render, bench and info name the
# times; one above it gets no warning.
cp "$src/tests/cli/path_under_terrain.json" "$out/dip.json"
expect_status 0 "render a path under the terrain" -- "$nimbus" render "$out/dip.json" --time 2 --size 16x9 --out "$out/dip.png"
expect_stderr "warning: camera under terrain 'hill' at t = 2.00 s"
grep -q '"camera/insideSolid": 1' "$out/dip.timings.json" || fail "the frame under the terrain is not flagged in the timings"
expect_status 0 "bench a path under the terrain" -- "$nimbus" bench "$out/dip.json" --frames 5 --runs 1 --warmup 0 --size 16x9 --out "$out/bench/dip.json"
expect_stderr "warning: camera under terrain 'hill' at t = 2.00 s"
[ "$(grep -c 'warning: camera under' "$out/stderr")" = 1 ] || fail "bench should warn once per run"
expect_status 0 "info --path under the terrain" -- "$nimbus" info "$out/dip.json" --path scene
grep -qE "camera under terrain 'hill' at t = [0-9.]+-[0-9.]+ s" "$out/stdout" || { fail "info --path does not list the times"; cat "$out/stdout"; }
# Placement help: info gives each terrain's height at a point, and each
# terrain, volume and cloud its size and world box.
expect_status 0 "info --at" -- "$nimbus" info "$out/dip.json" --at 0,0
grep -qE "^  hill +y = [0-9.-]+ m" "$out/stdout" || { fail "info --at gives no height"; cat "$out/stdout"; }
grep -q "65^2 grid, 1920 x 1920 m, spacing 30 x 30 m" "$out/stdout" || { fail "info lacks the terrain's size"; cat "$out/stdout"; }
expect_status 0 "info --at outside" -- "$nimbus" info "$out/dip.json" --at 5000,0
grep -qE "^  hill +outside it" "$out/stdout" || { fail "info --at outside the terrain"; cat "$out/stdout"; }
expect_status 2 "info --at with one number" -- "$nimbus" info "$out/dip.json" --at 5
expect_status 0 "info on volumes and clouds" -- "$nimbus" info
grep -qE "mri head .*181x217x181 uint8, .* world \(" "$out/stdout" || { fail "info lacks the volume's placement"; cat "$out/stdout"; }
grep -qE "cumulus .*lattice, 3200 x 400 x 3200 m, world \(" "$out/stdout" || { fail "info lacks the cloud's placement"; cat "$out/stdout"; }
expect_status 0 "info --path above the terrain" -- "$nimbus" info builtin:terrain --path builtin:fog-descent
grep -q "camera path check (271 frames at 30 fps.*: clear" "$out/stdout" || { fail "the fog descent should be clear"; cat "$out/stdout"; }
grep -q "warning" "$out/stderr" && fail "a clear path got a warning"

# Bad input: clear message naming the file and place, non-zero status, nothing written.
echo '{"entities": [{"camera": {"fov": "wide"}}]}' > "$out/bad.json"
expect_status 1 "bad scene" -- "$nimbus" render "$out/bad.json" --out "$out/bad.png"
expect_stderr "bad.json: /entities/0/camera/fov: expected a number, got a string"
[ -e "$out/bad.png" ] && fail "a failed render wrote an image"
expect_status 1 "missing scene" -- "$nimbus" render "$out/nope.json"
expect_stderr "nope.json: no such file"
echo '{"keyframes": [{"time": 0}]}' > "$out/badpath.json"
expect_status 1 "bad path" -- "$nimbus" render --path "$out/badpath.json" --size 8x8 --out "$out/x.png"
expect_stderr "badpath.json: /keyframes/0: missing key 'position'"
expect_status 2 "bad size" -- "$nimbus" render --size 12by4
expect_stderr "--size"
expect_status 1 "unknown builtin" -- "$nimbus" render builtin:nothing
expect_stderr "unknown built-in scene 'nothing'"
expect_status 1 "unwritable output" -- "$nimbus" render --size 8x8 --out /proc/nimbus/x.png
expect_status 2 "frames and time together" -- "$nimbus" render --frames 2 --time 1

# Regression runs (smoke mode: few frames, small images; the files and the
# verdict logic, never the timings).
expect_status 0 "bench" -- "$nimbus" bench builtin:cloud-outside --frames 3 --runs 2 --warmup 1 --size 48x27 --out "$out/bench/a.json"
for f in a.json a.csv; do [ -s "$out/bench/$f" ] || fail "bench did not write $f"; done
grep -q '"format": "nimbus-bench"' "$out/bench/a.json" || fail "bench JSON lacks its format"
grep -q '"revision"' "$out/bench/a.json" || fail "bench JSON lacks the build revision"
[ "$(wc -l < "$out/bench/a.csv")" = 7 ] || fail "bench CSV should have a header and 2 x 3 rows"
expect_status 0 "compare a run with itself" -- "$nimbus" compare "$out/bench/a.json" "$out/bench/a.json" --plot "$out/bench/self.svg"
grep -q "^frame .* same" "$out/stdout" || { fail "a run compared with itself is not 'same'"; cat "$out/stdout"; }
grep -q "<polyline" "$out/bench/self.svg" || fail "compare did not plot"
# The same run with every frame ten times slower is a regression.
sed -E 's/("frame": )([0-9]+\.[0-9eE+-]+)/\1\2e1/' "$out/bench/a.json" > "$out/bench/slow.json"
expect_status 1 "compare against a slower run" -- "$nimbus" compare "$out/bench/a.json" "$out/bench/slow.json"
grep -q "^frame .* slower" "$out/stdout" || { fail "ten times the frame time is not 'slower'"; cat "$out/stdout"; }
expect_status 2 "bad threshold" -- "$nimbus" compare "$out/bench/a.json" "$out/bench/a.json" --threshold lots
expect_stderr "--threshold"
expect_status 1 "compare a missing run" -- "$nimbus" compare "$out/bench/a.json" "$out/bench/none.json"
expect_stderr "none.json: no such file"
expect_status 1 "built-in path of another scene" -- "$nimbus" bench builtin:cloud-outside --path builtin:fog-descent --frames 1 --runs 1 --size 8x8 --out "$out/bench/x.json"
expect_stderr "belongs to builtin:terrain"
# A scene that starts from the path's scene (a base and edits) takes its paths.
printf '%s\n' '{"format": "nimbus-scene", "version": 1, "base": "builtin:cloud-outside", "edits": []}' > "$out/based.json"
expect_status 1 "built-in path of another scene, through a based scene" -- "$nimbus" bench "$out/based.json" --path builtin:fog-descent --frames 1 --runs 1 --size 8x8 --out "$out/bench/x.json"
expect_stderr "belongs to builtin:terrain"
printf '%s\n' '{"format": "nimbus-scene", "version": 1, "base": "builtin:volume-head", "edits": [{"entity": 2, "volumeActor": {"step": 2}}]}' > "$out/based-head.json"
expect_status 0 "a built-in path with a scene based on its scene" -- "$nimbus" bench "$out/based-head.json" --path builtin:volume-orbit --frames 1 --runs 1 --warmup 0 --size 16x16 --out "$out/bench/based.json"
expect_status 1 "unknown built-in path" -- "$nimbus" render --path builtin:nowhere --size 8x8 --out "$out/x.png"
expect_stderr "no such built-in path"
expect_status 0 "bench along a built-in path" -- "$nimbus" bench builtin:volume-head --path builtin:volume-orbit --frames 2 --runs 1 --warmup 0 --size 24x14 --out "$out/bench/orbit.json"
# The peer's orbit is the path of its three scenes (issue 18), and of no other.
expect_status 0 "the peer's orbit with the shaded peer scene" -- "$nimbus" bench builtin:vtk-shaded --path builtin:vtk-orbit --frames 2 --runs 1 --warmup 0 --size 24x24 --out "$out/bench/vtk.json"
expect_status 1 "the peer's orbit with another scene" -- "$nimbus" bench builtin:volume-head --path builtin:vtk-orbit --frames 1 --runs 1 --size 8x8 --out "$out/bench/x.json"
expect_stderr "builtin:vtk-composite, builtin:vtk-shaded, builtin:vtk-mip"
grep -q '"name": "builtin:volume-orbit"' "$out/bench/orbit.json" || fail "the run does not name its built-in path"
expect_status 0 "info lists built-in paths" -- "$nimbus" info --builtins
grep -q "fog-descent" "$out/stdout" || fail "info --builtins lacks the built-in paths"

# Anti-aliasing: --spp N, bounded, documented.
expect_status 0 "render --spp 4" -- "$nimbus" render builtin:media-mesh-inside --spp 4 --size 32x18 --out "$out/aa.png"
expect_status 2 "render --spp 0" -- "$nimbus" render builtin:media-mesh-inside --spp 0 --size 32x18 --out "$out/aa0.png"
"$nimbus" render --help | grep -q -- "--spp" || fail "render --help lacks --spp"

# Video: the frames encoded as they render, at the path's own rate; bad
# requests are usage errors; a failed encode keeps every frame.
expect_status 0 "render --video" -- "$nimbus" render builtin:volume-head --frames 9 --size 32x24 --out "$out/vframes" --video "$out/orbit.mp4"
expect_stderr "wrote $out/orbit.mp4"
if command -v ffprobe >/dev/null; then
  probe=$(ffprobe -v error -count_frames -select_streams v:0 -show_entries stream=codec_name,width,height,r_frame_rate,nb_read_frames -of default=nw=1 "$out/orbit.mp4")
  for want in codec_name=h264 width=32 height=24 nb_read_frames=9 r_frame_rate=1/1; do
    echo "$probe" | grep -qx "$want" || { fail "the video's $want is missing: $probe"; }
  done
else
  fail "ffprobe (Debian package ffmpeg) is needed to check the video"
fi
grep -q '"video": "orbit.mp4"' "$out/vframes/manifest.json" || fail "the manifest does not name the video"
expect_status 2 "--video with one frame" -- "$nimbus" render builtin:volume-head --size 32x24 --out "$out/v1.png" --video "$out/v1.mp4"
expect_status 2 "--video with an odd size" -- "$nimbus" render builtin:volume-head --frames 3 --size 33x24 --out "$out/vodd" --video "$out/vodd.mp4"
expect_status 2 "--video with an unknown container" -- "$nimbus" render builtin:volume-head --frames 3 --size 32x24 --out "$out/vx" --video "$out/v.nosuchformat"
# The file-size limit stops the video's last write, never a frame: every
# frame is kept, no half-written video is left, and the status says so.
( trap '' XFSZ; ulimit -f 12; exec "$nimbus" render builtin:volume-head --frames 30 --size 64x48 -q --out "$out/vfull" --video "$out/vfull.mp4" ) >"$out/stdout" 2>"$out/stderr"
[ $? = 1 ] || fail "a failed encode should exit 1"
expect_stderr "vfull.mp4: cannot finish the video: File too large; the 30 frames are in"
[ "$(ls "$out/vfull"/frame_*.png | wc -l)" = 30 ] || fail "a failed encode lost frames"
[ ! -e "$out/vfull.mp4" ] && [ ! -e "$out/.vfull.mp4.part" ] || fail "a failed encode left a video behind"

# The accuracy report (smoke mode) and --max-error reading it.
expect_status 0 "accuracy" -- "$nimbus" accuracy builtin:cloud-outside --frames 1 --repeat 1 --size 48x27 --out "$out/acc"
for f in accuracy.md accuracy.svg accuracy.json; do [ -s "$out/acc/$f" ] || fail "accuracy did not write $f"; done
grep -q "## cloud.accuracy" "$out/acc/accuracy.md" || fail "the report lacks the cloud accuracy table"
grep -q '"front": true' "$out/acc/accuracy.json" || fail "the report has no Pareto front"
expect_status 0 "render --max-error" -- "$nimbus" render builtin:cloud-outside --max-error 1 --accuracy-report "$out/acc/accuracy.json" --size 16x9 --out "$out/me.png"
expect_stderr "--max-error 1: chose"
grep -q "verified on this render's frames: RMSE" "$out/stderr" || fail "--max-error does not verify its choice"
# A report that claims too little error for its cheapest point: the
# verification measures it, says so, and falls back to a finer front point.
python3 - "$out/acc/accuracy.json" "$out/acc/lying.json" <<'PY'
import json, sys
d = json.load(open(sys.argv[1]))
cheapest = min((c for c in d["configurations"] if c["front"]), key=lambda c: c["ms"])
cheapest["rmse"] = 1e-9
json.dump(d, open(sys.argv[2], "w"))
PY
expect_status 0 "render --max-error falls back" -- "$nimbus" render builtin:cloud-outside --max-error 0.001 --accuracy-report "$out/acc/lying.json" --size 16x9 --out "$out/me2.png"
expect_stderr "(report: 1e-09); trying a finer one"
expect_stderr "verified on this render's frames"
expect_stderr "the accuracy report was measured at 48x27, this render is 16x9"
expect_status 0 "render --max-error --no-verify" -- "$nimbus" render builtin:cloud-outside --max-error 1 --no-verify --accuracy-report "$out/acc/accuracy.json" --size 16x9 --out "$out/me3.png"
expect_stderr "not verified"
expect_status 2 "--reference excludes --max-error" -- "$nimbus" render builtin:cloud-outside --reference --max-error 1 --size 16x9 --out "$out/r.png"
expect_status 0 "render --reference" -- "$nimbus" render builtin:cloud-outside --reference --size 16x9 --out "$out/ref.png"
expect_stderr "rendering the reference"
expect_status 1 "render --max-error too small" -- "$nimbus" render builtin:cloud-outside --max-error 0 --accuracy-report "$out/acc/accuracy.json" --size 16x9 --out "$out/me0.png"
expect_stderr "no measured configuration has RMSE <= 0"

if [ "$failures" -gt 0 ]; then
  echo "$failures CLI check(s) failed"
  exit 1
fi
echo "all CLI checks passed"
