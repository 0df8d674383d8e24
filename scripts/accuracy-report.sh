#!/usr/bin/env bash
# Regenerates the accuracy-versus-time reports of the built-in scenes
# (docs/accuracy.md summarises them): runs `nimbus accuracy` on each and
# copies the report (Markdown, SVG plot, JSON) to docs/accuracy/<scene>/.
# Usage: scripts/accuracy-report.sh [build-dir]   (about 10 minutes on 2 cores)
set -euo pipefail
build=${1:-build}
cd "$(dirname "$0")/.."
for scene in default terrain clouds volume-head; do
  out="out/accuracy/$scene"
  arg="builtin:$scene"
  [ "$scene" = default ] && arg=""
  echo "== $scene"
  # shellcheck disable=SC2086
  "$build/bin/nimbus" accuracy $arg --frames 3 --size 320x180 --out "$out"
  mkdir -p "docs/accuracy/$scene"
  cp "$out/accuracy.md" "$out/accuracy.svg" "$out/accuracy.json" "docs/accuracy/$scene/"
done
