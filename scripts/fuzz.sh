#!/usr/bin/env bash
# The sanitizer and fuzz job (part of the README's test command):
#  1. builds the libraries, the loader and unit tests and the libFuzzer
#     harnesses of fuzz/ with clang-14, AddressSanitizer and
#     UndefinedBehaviorSanitizer into ./build-fuzz ($NIMBUS_FUZZ_BUILD_DIR);
#  2. runs the unit tests under the sanitizers;
#  3. replays every seed corpus fuzz/corpus/<name>/ (crashes found before
#     are kept there as regression inputs);
#  4. fuzzes each harness for $NIMBUS_FUZZ_RUNS inputs (default 5000)
#     from seed $NIMBUS_FUZZ_SEED (default 1), starting each time from the
#     seed corpus alone, so every machine tries the same inputs and a run
#     here reproduces CI's; new inputs go to build-fuzz/corpus/<name>/,
#     never into git. NIMBUS_FUZZ_SECONDS=N fuzzes for N seconds instead
#     (to explore; how far that gets depends on the machine).
# -O2, not -O1: clang 14's -O1 runs only the always-inliner, so glm's and
# OpenVDB's one-line functions stay calls and the tests ran 20-50 times
# slower than in Release (minutes for a loader test); -O2 inlines them and
# the sanitizers still check every access.
# Any sanitizer report, crash, leak or timeout fails it; third-party
# headers are left uninstrumented (fuzz/sanitizer-ignorelist.txt) and
# third-party libraries' own leaks suppressed (fuzz/lsan-suppressions.txt). Needs
# clang-14 and libclang-rt-14-dev (scripts/setup.sh installs them).
set -euo pipefail
cd "$(dirname "$0")/.."
build="${NIMBUS_FUZZ_BUILD_DIR:-build-fuzz}"
runs="${NIMBUS_FUZZ_RUNS:-5000}"
seconds="${NIMBUS_FUZZ_SECONDS:-}"
jobs="$(nproc 2>/dev/null || echo 2)"
if [ ! -f "$build/CMakeCache.txt" ]; then
  CC=clang-14 CXX=clang++-14 cmake -S . -B "$build" -G Ninja -DCMAKE_BUILD_TYPE=Debug \
    -DCMAKE_CXX_FLAGS="-O2 -g1 -fno-sanitize-recover=undefined -fsanitize-ignorelist=$PWD/fuzz/sanitizer-ignorelist.txt" \
    -DNIMBUS_SANITIZE=ON -DNIMBUS_FUZZ=ON -DNIMBUS_BUILD_BENCH=OFF -DNIMBUS_BUILD_EDITOR=OFF >/dev/null
fi
tests=(engine_unit_tests volumes_unit_tests content_unit_tests terrain_unit_tests perf_unit_tests)
cmake --build "$build" -j "$jobs" --target fuzzers "${tests[@]}"
echo "fuzz.sh: built in ${SECONDS} s"

export ASAN_OPTIONS="detect_leaks=1:abort_on_error=1:allocator_may_return_null=1"
export UBSAN_OPTIONS="print_stacktrace=1:halt_on_error=1"
export LSAN_OPTIONS="suppressions=$PWD/fuzz/lsan-suppressions.txt"
echo "fuzz.sh: unit tests under ASan and UBSan"
# BuiltinPaths samples every built-in path at 30 fps against full terrains,
# and two cloud C-LOD tests sweep hundreds of camera steps through the same
# refinement code the other CloudLod tests run: minutes under ASan (about
# 3 of the job's) for code the other tests cover; they run in ctest.
skip="BuiltinPaths.*:CloudLod.FieldIsContinuousAcrossRefinementEvents:CloudLod.MorphingChangesTheFieldInProportionToTheStep"
for t in "${tests[@]}"; do
  start=$SECONDS
  "$build/tests/$t" --gtest_brief=1 --gtest_filter=-"$skip" ||
    { echo "fuzz.sh: $t failed under the sanitizers"; exit 1; }
  echo "fuzz.sh: $t passed in $((SECONDS - start)) s"
done

status=0
for dir in fuzz/corpus/*/; do
  name=$(basename "$dir")
  fuzzer="$build/fuzz/fuzz_$name"
  work="$build/corpus/$name"
  mkdir -p "$work" "$build/crashes/$name"
  echo "fuzz.sh: $name: replaying $(ls "$dir" | wc -l) seeds"
  if ! "$fuzzer" -runs=0 -timeout=30 -rss_limit_mb=4096 "$dir" >"$build/crashes/$name/replay.log" 2>&1; then
    echo "fuzz.sh: $name: a seed input fails:"; tail -30 "$build/crashes/$name/replay.log"; status=1; continue
  fi
  # A fixed seed and count of inputs from the seed corpus alone: the same
  # mutations on every machine, so CI does not pass or fail by chance (a
  # time limit would let a faster machine get further).
  if [ -n "$seconds" ]; then limit=(-max_total_time="$seconds"); what="${seconds} s"
  else limit=(-runs="$runs"); what="$runs inputs"; rm -rf "$work"; mkdir -p "$work"; fi
  echo "fuzz.sh: $name: fuzzing $what (at ${SECONDS} s)"
  if ! "$fuzzer" -seed="${NIMBUS_FUZZ_SEED:-1}" "${limit[@]}" -timeout=30 -rss_limit_mb=4096 -max_len=65536 \
       -artifact_prefix="$build/crashes/$name/" "$work" "$dir" >"$build/crashes/$name/fuzz.log" 2>&1; then
    echo "fuzz.sh: $name: fuzzing found a failure (input in $build/crashes/$name/; add it to $dir):"
    tail -30 "$build/crashes/$name/fuzz.log"; status=1
  fi
done
[ "$status" = 0 ] && echo "fuzz.sh: all sanitizer tests, seeds and fuzzing passed in ${SECONDS} s"
exit "$status"
