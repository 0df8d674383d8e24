#!/usr/bin/env bash
# nimbus render under mpirun (apps/nimbus/mpi_support.h), on one machine:
# 2 and 4 ranks, static and dynamic scheduling, give the frames of a
# single-process run byte for byte, and the job's timings list every frame
# once; a rank killed mid-run fails the job, and --resume completes it with
# the same images. Usage: test_mpi.sh NIMBUS MPIRUN OUTDIR
set -u
nimbus=$1
mpirun=$2
out=$3
rm -rf "$out" && mkdir -p "$out"
failures=0
fail() { echo "FAIL: $*"; failures=$((failures + 1)); }
export OMPI_ALLOW_RUN_AS_ROOT=1 OMPI_ALLOW_RUN_AS_ROOT_CONFIRM=1  # CI runs as root
run=("$nimbus" render builtin:multiball --frames 12 --fps 2 --size 64x48 -q)
"${run[@]}" --out "$out/single" || fail "the single-process run failed"
same() {  # same FOLDER: its frames are the single run's, byte for byte
  [ "$(ls "$1"/frame_*.png 2>/dev/null | wc -l)" = 12 ] || fail "$1: not 12 frames"
  for f in "$out"/single/frame_*.png; do cmp -s "$f" "$1/$(basename "$f")" || fail "$1: $(basename "$f") differs"; done
}
for np in 2 4; do
  for schedule in static dynamic; do
    dir="$out/np$np-$schedule"
    "$mpirun" --oversubscribe -np $np "${run[@]}" --schedule $schedule --out "$dir" > "$dir.log" 2>&1 ||
      { fail "mpirun -np $np --schedule $schedule failed"; cat "$dir.log"; }
    same "$dir"
    python3 -c "import json,sys; f=[x['frame'] for x in json.load(open(sys.argv[1]))['frames']]; sys.exit(f != list(range(12)))" \
      "$dir/timings.json" || fail "$dir/timings.json does not list frames 0-11 once each"
    [ "$(ls "$dir"/manifest.rank-*-of-$np.json | wc -l)" = $np ] || fail "$dir: not one manifest per rank"
  done
done
# A rank killed mid-run: the job fails; --resume renders only what is missing.
kill_run=("$nimbus" render builtin:default --frames 12 --size 320x180)
"${kill_run[@]}" -q --out "$out/default" > /dev/null 2>&1 || fail "the single default-scene run failed"
"$mpirun" --oversubscribe -np 2 "${kill_run[@]}" -q --out "$out/killed" > "$out/killed.log" 2>&1 &
job=$!
for _ in $(seq 1 600); do  # until two frames are journaled (at most 30 s)
  [ "$(cat "$out"/killed/frames.*.log 2>/dev/null | grep -c '^frame_')" -ge 2 ] && break
  sleep 0.05
done
victim=$(pgrep -f "render builtin:default --frames 12 --size 320x180 -q --out $out/killed" | grep -v "^$job$" | tail -1)
[ -n "$victim" ] && kill -9 "$victim"
wait $job
status=$?
[ "$status" != 0 ] || fail "the job with a killed rank exited 0"
before=$(cat "$out"/killed/frames.*.log | grep -c '^frame_')
[ "$before" -lt 12 ] || fail "the rank was not killed mid-run ($before frames journaled)"
"$mpirun" --oversubscribe -np 2 "${kill_run[@]}" --resume --out "$out/killed" > "$out/resumed.log" 2>&1 ||
  { fail "the resumed job failed"; cat "$out/resumed.log"; }
grep -q "of this part's 12 frames are written already" "$out/resumed.log" || { fail "the resumed job kept no frame"; cat "$out/resumed.log"; }
for f in "$out"/default/frame_*.png; do
  cmp -s "$f" "$out/killed/$(basename "$f")" || fail "the resumed job's $(basename "$f") differs from the single run's"
done
if [ $failures -eq 0 ]; then echo "all MPI checks passed"; else echo "$failures MPI check(s) failed"; exit 1; fi
