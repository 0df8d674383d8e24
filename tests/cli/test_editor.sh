#!/usr/bin/env bash
# The editor under Xvfb (Mesa llvmpipe): opens a window, renders frames,
# writes a screenshot that shows the frame and the UI; a scripted editing
# run; bad input; the UI never waiting on the renderer.
# Usage: test_editor.sh EDITOR OUTDIR NIMBUS
set -u
editor=$(realpath "$1")
out=$(realpath -m "$2")
nimbus=$(realpath "$3")
rm -rf "$out" && mkdir -p "$out"
printf 'wait-final\nquit\n' > "$out/shot.txt"
xvfb-run -a -s "-screen 0 800x600x24" "$editor" --script "$out/shot.txt" --size 480x270 --screenshot "$out/shot.png" || {
  echo "FAIL: nimbus-editor exited with $?"; exit 1; }
[ -s "$out/shot.png" ] || { echo "FAIL: no screenshot"; exit 1; }
# What the window shows, read from the screenshot's pixels: the rendered
# frame left of the panel (the default scene: a bright sky and mountains at
# the frame's top right, green ground at its bottom right) and the panel
# (dark, with light text). A blank or black window, or a missing panel, fails.
regions=$(python3 "$(dirname "$0")/png_regions.py" "$out/shot.png" 184,0,264,40 184,200,264,270 280,150,470,260) || {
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

here="$(cd "$(dirname "$0")" && pwd)"
stat() { python3 -c 'import json,sys; print(json.load(open(sys.argv[1]))[sys.argv[2]])' "$1" "$2"; }
# changed_only_in_centre WHAT MIN CORNER1 CORNER2 CENTRE: before.png and
# after.png differ over the CENTRE region (a share above MIN of its pixels)
# and are bit-identical in the two corner regions (x0,y0,x1,y1 in [0, 1]).
changed_only_in_centre() {
  local d
  d=$(python3 "$here/png_diff.py" before.png after.png "$3" "$4" "$5") || { echo "FAIL: cannot compare the $1 frames"; return 1; }
  echo "$d"
  echo "$d" | python3 -c '
import sys
what, least = sys.argv[1], float(sys.argv[2])
l = sys.stdin.read().split("\n")
c1, c2, centre = (float(l[i].split()[-1]) for i in (1, 2, 3))
ok = c1 == 0 and c2 == 0 and centre > least
print(what + " checks passed" if ok else "FAIL: the %s should change the centre (%.3f) and not the corners (%.3f, %.3f)" % (what, centre, c1, c2))
sys.exit(0 if ok else 1)' "$1" "$2"
}
# repeat N WORD: the script line WORD, N times.
repeat() { for _ in $(seq "$1"); do echo "$2"; done; }

# A scripted editing run (docs/editor.md): load a scene with a volume actor,
# fly, pick the actor, drag an opacity point and change a colour stop,
# record a three-key path, save. The panels' screenshots stay in $out/edit/.
mkdir -p "$out/edit" && cd "$out/edit" || exit 1
cat > scene.json <<'JSON'
{"format": "nimbus-scene", "version": 1, "entities": [
  {"name": "camera", "transform": {"position": [0, 0.1, 0.8], "lookAt": [0, 0, 0]}, "camera": {"fov": 40, "near": 0.01}},
  {"name": "sun", "sun": {"elevationDegrees": 50, "azimuthDegrees": 30}},
  {"name": "sky", "sky": {}},
  {"name": "ball", "transform": {"position": [0, 0, 0]}, "volumeActor": {"volume": "phantom:sphere:64", "transferFunction": {"preset": "ct-bone"}}}
]}
JSON
cp scene.json original.json
cat > edit.txt <<'TXT'
wait-final
fly 0 0 0.02
wait-final
frame-save before.png
pick 0.5 0.5
expect-selected volumeActor
wait-volume
screenshot panels-selected.png
tf-move 1 0.5 0.5 drag
tf-move 1 0.6 0.7
tf-color 0 1 0.2 0.1
wait-final
frame-save after.png
screenshot panels-edited.png
set-position 0 0.01 0
set-step 0.5
key
fly 0.05 0 0
advance 1
key
fly 0.05 0 0.02
advance 1
key
path-save recorded.path.json
scene-save
scene-save a.json
undo
undo
undo
undo
undo
undo
undo
undo
scene-save undone.json
redo
redo
redo
redo
redo
redo
redo
redo
scene-save b.json
screenshot panels-saved.png
quit
TXT
xvfb-run -a -s "-screen 0 1280x1024x24" "$editor" scene.json --size 1200x900 --script edit.txt --stats stats.json > log 2>&1 || {
  echo "FAIL: the scripted editing run failed"; cat log; exit 1; }
for f in panels-selected.png panels-edited.png panels-saved.png before.png after.png scene.json.bak scene.ball.tf.json scene.path.json recorded.path.json; do
  [ -s "$f" ] || { echo "FAIL: the editing run wrote no $f"; cat log; exit 1; }
done
cmp -s scene.json.bak original.json || { echo "FAIL: the backup is not the scene as it was"; exit 1; }
# The edit changed the frame over the volume and nowhere else (the sky
# around its box is bit-identical).
changed_only_in_centre frame 0.2 0,0,0.12,0.12 0.88,0,1,0.12 0.4,0.4,0.6,0.6 || exit 1
# Undo and redo round-trip the edits exactly (three keys, a move and a ray
# step in the inspector, a colour, two drag steps); undoing really undid them.
cmp -s a.ball.tf.json b.ball.tf.json || { echo "FAIL: redo did not restore the transfer function exactly"; exit 1; }
cmp -s <(sed 's/"a\./"X./g' a.json) <(sed 's/"b\./"X./g' b.json) || { echo "FAIL: the scene after undo and redo differs"; exit 1; }
cmp -s a.ball.tf.json undone.ball.tf.json && { echo "FAIL: undo changed nothing"; exit 1; }
python3 - <<'PY' || { echo "FAIL: the inspector's move is not in the saved scene (or undo kept it)"; exit 1; }
import json
ball = lambda f: json.load(open(f))["entities"][3]
a, u = ball("a.json"), ball("undone.json")
assert abs(a["transform"]["position"][1] - 0.01) < 1e-6 and abs(u["transform"]["position"][1]) < 1e-6, (a, u)
# The knob merges into the actor: its volume and transfer function stay.
v = a["volumeActor"]
assert v["step"] == 0.5 and v["volume"] == "phantom:sphere:64" and v["transferFunction"] == {"file": "a.ball.tf.json"}, v
PY
# The UI never waited on the render thread.
[ "$(stat stats.json missedUiFrames)" = 0 ] || { echo "FAIL: missed UI frames"; cat stats.json; exit 1; }
# The saved scene and path reload in the CLI.
"$nimbus" render scene.json --out cli.png --size 160x90 > /dev/null 2>&1 || { echo "FAIL: nimbus render of the saved scene"; exit 1; }
"$nimbus" render original.json --path recorded.path.json --frames 3 --out path-frames --size 160x90 > /dev/null 2>&1 || {
  echo "FAIL: nimbus render --path of the recorded path"; exit 1; }

# Every component in the inspector: members of a cloud, a terrain's nested
# material, the fog, a medium box; a source changed (reloaded); components
# removed and added; an entity added and removed. Refused values are
# messages. Undo takes the document back byte for byte; redo gives the
# edited scene again; the saved scene loads and renders in the CLI.
mkdir -p "$out/every" && cd "$out/every" || exit 1
cat > scene.json <<'JSON'
{"format": "nimbus-scene", "version": 1, "entities": [
  {"name": "camera", "transform": {"position": [0, 40, 170], "lookAt": [0, 20, 0]}, "camera": {"fov": 50}},
  {"name": "sun", "sun": {"elevationDegrees": 35, "azimuthDegrees": 40}},
  {"name": "sky", "sky": {}},
  {"name": "ground", "terrain": {"source": {"procedural": {"size": 65, "spacing": 6, "height": 30, "seed": 3}}},
   "groundFog": {"source": {"valleys": {"level": 8}}}},
  {"name": "cloud", "transform": {"position": [0, 60, -40]},
   "cloud": {"source": {"procedural": {"dims": [25, 13, 25], "cellSize": 8, "seed": 5}}}},
  {"name": "smoke", "transform": {"position": [-30, 20, 40], "scale": 10}, "homogeneousMedium": {"sigmaT": 0.1}},
  {"name": "ball", "transform": {"position": [30, 25, 40], "scale": 0.5},
   "volumeActor": {"volume": "phantom:sphere:32", "transferFunction": {"preset": "ct-bone"}}}
]}
JSON
cp scene.json original.json
cat > every.txt <<'TXT'
wait-final
scene-save start.json
select cloud
set cloud densityThreshold 0.2
set cloud render "ray"
set cloud tableValues 1
expect-message tableValues: must be in [2, 1024]
wait-final
screenshot panels-cloud.png
select ground
set terrain material {"snowLine": 0.5, "rockSlope": 0.4}
set groundFog extinction 0.01
set groundFog profile "constant"
select smoke
set homogeneousMedium sigmaT 0.3
remove-component homogeneousMedium
add-component mesh
select ball
set-source volumeActor volume "phantom:torus:32"
set volumeActor isosurfaces [{"value": 0.5, "color": [1, 0, 0], "opacity": 1}]
set volumeActor mode "mixed"
wait-final
screenshot panels-ball.png
add-entity
add-component homogeneousMedium
set transform position [0, 30, 60]
add-entity
remove-entity
wait-final
frame-save edited.png
scene-save a.json
TXT
{ repeat 16 undo; echo "scene-save undone.json"; repeat 16 redo; echo "scene-save b.json"; echo quit; } >> every.txt
xvfb-run -a -s "-screen 0 1280x1024x24" "$editor" scene.json --size 1200x900 --script every.txt --stats stats.json > log 2>&1 || {
  echo "FAIL: the every-component run failed"; cat log; exit 1; }
cmp -s start.json undone.json || { echo "FAIL: undoing every edit does not give the scene as it was"; diff start.json undone.json | head; exit 1; }
cmp -s <(sed 's/"a\./"X./g' a.json) <(sed 's/"b\./"X./g' b.json) || { echo "FAIL: redo does not give the edited scene"; diff a.json b.json | head; exit 1; }
python3 - <<'PY' || { echo "FAIL: the saved scene lacks the edits"; cat a.json; exit 1; }
import json
s = json.load(open("a.json"))["entities"]
by = {e.get("name"): e for e in s}
assert by["cloud"]["cloud"]["densityThreshold"] == 0.2 and by["cloud"]["cloud"]["render"] == "ray", by["cloud"]
assert by["cloud"]["cloud"]["source"]["procedural"]["seed"] == 5, by["cloud"]   # the source stays
assert by["ground"]["terrain"]["material"]["snowLine"] == 0.5, by["ground"]
assert by["ground"]["groundFog"]["profile"] == "constant", by["ground"]
assert "homogeneousMedium" not in by["smoke"] and by["smoke"]["mesh"]["primitive"] == "box", by["smoke"]
v = by["ball"]["volumeActor"]
assert v["volume"] == "phantom:torus:32" and v["mode"] == "mixed" and len(v["isosurfaces"]) == 1, v
assert len(s) == 8, [e.get("name") for e in s]  # one entity added, the other removed
assert s[7]["homogeneousMedium"]["sigmaT"] == 0.1 and s[7]["transform"]["position"] == [0, 30, 60], s[7]
PY
"$nimbus" render a.json --out cli.png --size 160x90 > /dev/null 2>&1 || { echo "FAIL: nimbus render of the scene the inspector edited"; exit 1; }
[ "$(stat stats.json missedUiFrames)" = 0 ] || { echo "FAIL: missed UI frames in the every-component run"; cat stats.json; exit 1; }
cd "$out/edit" || exit 1

# The drill (paper 002): burrs where the cursor ray meets an editable
# actor's material erode it in the view; the frame changes over the actor
# and nowhere else; without an editable actor it is a message.
mkdir -p "$out/drill" && cd "$out/drill" || exit 1
cat > scene.json <<'JSON'
{"format": "nimbus-scene", "version": 1, "entities": [
  {"name": "camera", "transform": {"position": [0, 0.05, 0.5], "lookAt": [0, 0, 0]}, "camera": {"fov": 40, "near": 0.01}},
  {"name": "sun", "sun": {"elevationDegrees": 50, "azimuthDegrees": 30}},
  {"name": "sky", "sky": {}},
  {"name": "plain", "transform": {"position": [0.3, 0, -2]}, "volumeActor": {"volume": "phantom:sphere:32"}},
  {"name": "bone", "volumeActor": {"volume": "phantom:temporal-bone:96", "editable": true, "shading": true,
   "transferFunction": {"colors": [[0, 0, 0, 0], [60, 0.8, 0.5, 0.4], [220, 1, 0.97, 0.9]],
                        "opacities": [[0, 0], [40, 0], [70, 0.02], [200, 0.7], [255, 0.9]]}}}
]}
JSON
cat > drill.txt <<'TXT'
wait-final
frame-save before.png
select plain
drill 0.5 0.5
expect-message needs an editable volume actor
select bone
drill 0.5 0.5 8
wait-final
drill 0.5 0.5 8
wait-final
drill 0.5 0.5 8
wait-final
frame-save after.png
screenshot panels-drill.png
select plain
save-voxels
expect-message needs an editable volume actor
select bone
save-voxels
wait-final
frame-save reloaded.png
scene-save
quit
TXT
xvfb-run -a -s "-screen 0 1024x768x24" "$editor" scene.json --size 900x600 --script drill.txt > log 2>&1 || {
  echo "FAIL: the drill run failed"; cat log; exit 1; }
changed_only_in_centre drill 0.05 0,0,0.1,0.1 0.9,0.9,1,1 0.45,0.4,0.55,0.6 || exit 1
# Nothing lost: the eroded voxels saved beside the scene, which now loads
# the actor from them (its value range kept) and renders as it was.
[ -s scene.bone.eroded.nrrd ] || { echo "FAIL: save-voxels wrote no scene.bone.eroded.nrrd"; ls; exit 1; }
cmp -s after.png reloaded.png || { echo "FAIL: the actor reloaded from its saved voxels renders otherwise"; exit 1; }
python3 - <<'PY' || exit 1
import json
bone = [e for e in json.load(open("scene.json"))["entities"] if e.get("name") == "bone"][0]["volumeActor"]
assert bone["volume"] == "scene.bone.eroded.nrrd" and bone["editable"] is True, bone
assert bone["valueRange"][0] < bone["valueRange"][1], bone
PY
"$nimbus" render scene.json --out saved.png --size 96x64 > /dev/null 2>&1 || { echo "FAIL: nimbus render of the scene with saved voxels"; exit 1; }
echo "save-voxels checks passed"
cd "$out/edit" || exit 1

# Bad input: a clear message, no crash, the editor goes on, no file lost.
echo 'not json' > malformed.json
cp original.json pristine.json
cat > bad.txt <<'TXT'
wait-final
pick 0.5 0.5
wait-volume
tf-remove 0
tf-remove 0
tf-remove 0
tf-remove 0
tf-remove 0
expect-message at least two opacity points
tf-range 5 1
expect-message inverted range
tf-range 1 1
expect-message zero-width range
tf-load malformed.json
expect-message malformed.json
tf-save /proc/nimbus-editor-test/tf.json
expect-message /proc/nimbus-editor-test/tf.json
quit
TXT
xvfb-run -a -s "-screen 0 1024x768x24" "$editor" original.json --size 900x600 --script bad.txt > badlog 2>&1 || {
  echo "FAIL: the bad-input run failed"; cat badlog; exit 1; }
cmp -s original.json pristine.json || { echo "FAIL: the bad-input run changed the scene file"; exit 1; }
for m in "at least two opacity points" "inverted range" "zero-width range" "malformed.json"; do
  grep -q "$m" badlog || { echo "FAIL: no message '$m' on stderr"; cat badlog; exit 1; }
done

# The default scene: its final frames take far longer than a UI frame, and
# the UI still never waits.
cat > fly.txt <<'TXT'
wait-final
fly 0 0 20
wait-final
key
fly 0 5 20
advance 2
key
path-save default.path.json
scene-save default-edited.json
quit
TXT
xvfb-run -a -s "-screen 0 800x600x24" "$editor" --size 640x360 --script fly.txt --stats default-stats.json > flylog 2>&1 || {
  echo "FAIL: the default-scene run failed"; cat flylog; exit 1; }
[ "$(stat default-stats.json missedUiFrames)" = 0 ] || { echo "FAIL: missed UI frames on the default scene"; cat default-stats.json; exit 1; }
# A built-in scene saves as its base with the edits, and renders in the CLI
# as the built-in scene with the recorded path does.
grep -q '"base": "builtin:default"' default-edited.json || { echo "FAIL: the saved default scene names no base"; cat default-edited.json; exit 1; }
"$nimbus" render default-edited.json --time 1 --size 96x54 --out saved.png > /dev/null 2>&1 || { echo "FAIL: nimbus render of the saved default scene"; exit 1; }
"$nimbus" render --path default.path.json --time 1 --size 96x54 --out builtin.png > /dev/null 2>&1 || { echo "FAIL: nimbus render --path"; exit 1; }
cmp -s saved.png builtin.png || { echo "FAIL: the saved default scene renders another picture than the built-in scene with its path"; exit 1; }
echo "editor checks passed (screenshots in $out/edit/, $out/every/ and $out/drill/)"
