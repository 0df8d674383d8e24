#!/usr/bin/env bash
# The editor's benchmarks (issue 13), under Xvfb: the latency from a
# transfer-function edit to the frame on screen for the MRI head
# (builtin:volume-head, Colin27 from mricron-data), at the preview and the
# full resolution; the UI frame rate while the render thread works; and the
# time to refine to full quality after the camera stops, on builtin:default
# and builtin:volume-head. Prints medians; the stats files stay in
# ${NIMBUS_BENCH_OUT:-out/editor-bench}/. Usage: scripts/editor-bench.sh [SCALE]
# (SCALE: the full resolution relative to the viewport, default 1).
set -euo pipefail
cd "$(dirname "$0")/.."
editor="$PWD/build/bin/nimbus-editor"
out="${NIMBUS_BENCH_OUT:-out/editor-bench}"
scale="${1:-1}"
mkdir -p "$out"
{
  echo "wait-final"
  echo "pick 0.5 0.5"
  echo "expect-selected volumeActor"
  echo "wait-volume"
  echo "wait-final"
  # Edits as a drag makes them (the fast table), then released (exact).
  for i in 1 2 3 4 5 6; do
    if [ $((i % 2)) = 0 ]; then echo "tf-window -2 1 drag"; else echo "tf-window 2 1 drag"; fi
    echo "wait-final"
  done
  for i in 1 2 3 4 5 6; do
    if [ $((i % 2)) = 0 ]; then echo "tf-window -2 1"; else echo "tf-window 2 1"; fi
    echo "wait-final"
  done
  for i in 1 2 3 4 5; do echo "fly 0 0 0.02"; echo "wait-final"; done
  echo "quit"
} > "$out/head.txt"
{
  echo "wait-final"
  for i in 1 2 3 4 5; do echo "fly 0 0 5"; echo "wait-final"; done
  echo "quit"
} > "$out/default.txt"
# A slow drag: a window/level step every 400 ms (longer than a preview,
# shorter than a full frame), not waiting for frames, then the release;
# with and without cancelling the full frame a step makes out of date.
{
  echo "wait-final"
  echo "pick 0.5 0.5"
  echo "expect-selected volumeActor"
  echo "wait-volume"
  echo "wait-final"
  for i in $(seq 1 12); do
    if [ $((i % 2)) = 0 ]; then echo "tf-window -2 1 drag"; else echo "tf-window 2 1 drag"; fi
    echo "wait-ms 400"
  done
  echo "tf-window 0 1"
  echo "wait-final"
  echo "quit"
} > "$out/drag.txt"
run() {  # scene script stats [editor options]
  xvfb-run -a -s "-screen 0 1400x800x24" "$editor" "$1" --size 1280x720 --scale "$scale" --script "$2" --stats "$3" "${@:4}" >/dev/null
}
run builtin:volume-head "$out/head.txt" "$out/head-stats.json"
run builtin:default "$out/default.txt" "$out/default-stats.json"
run builtin:volume-head "$out/drag.txt" "$out/drag-stats.json"
run builtin:volume-head "$out/drag.txt" "$out/drag-nocancel-stats.json" --no-cancel
python3 - "$out" "$scale" <<'PY'
import json, sys, statistics as st
out, scale = sys.argv[1], sys.argv[2]
def med(v): return st.median(v) if v else float("nan")
for name in ("head", "default"):
    d = json.load(open(f"{out}/{name}-stats.json"))
    ui = d["uiFrameMsWhileRendering"][1:]  # the first frame sets up fonts
    print(f"{name} (full resolution = {scale} x the 850x720 viewport):")
    if d["editToPreviewMs"]:
        p, f = d["editToPreviewMs"], d["editToFinalMs"]
        print(f"  TF edit while dragging (fast table) -> frame on screen: preview {med(p[:6]):.0f} ms, full resolution {med(f[:6]):.0f} ms")
        print(f"  TF edit released (exact table)      -> frame on screen: preview {med(p[6:]):.0f} ms, full resolution {med(f[6:]):.0f} ms")
    print(f"  refine to full quality after the camera stops: {med(d['refineAfterViewChangeMs'][1:]):.0f} ms (median of {len(d['refineAfterViewChangeMs']) - 1})")
    print(f"  UI while rendering: {1000.0 / med(ui):.0f} frames/s (median {med(ui):.1f} ms), missed UI frames {d['missedUiFrames']} of {d['uiFrames']}")
print("head, a drag (a window/level step every 400 ms, then the release):")
for name, label in (("drag", "cancelling"), ("drag-nocancel", "not cancelling (--no-cancel)")):
    d = json.load(open(f"{out}/{name}-stats.json"))
    p = d["editToPreviewMs"][:12]
    print(f"  {label}: step -> its frame on screen median {med(p):.0f} ms, worst {max(p) if p else float('nan'):.0f} ms; "
          f"full-quality frames cancelled {d['refinementsCancelled']}; release -> final {d['editToFinalMs'][-1] if d['editToFinalMs'] else float('nan'):.0f} ms")
PY
