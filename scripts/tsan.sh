#!/usr/bin/env bash
# The ThreadSanitizer job (part of the README's test command): builds the
# libraries, tests/threads/ and the editor's headless tests with clang-14
# and -fsanitize=thread into ./build-tsan ($NIMBUS_TSAN_BUILD_DIR) and runs
# thread_tests (every threaded stage of the renderer on 1, 2 and 4 threads,
# engines rendering at once from their own threads) and editor_unit_tests
# (the editor's render thread: commands posted from another thread while it
# renders, picks, frames taken).
#
# Scope (issue 12): nimbus's own synchronisation. In this build parallel.h
# runs every loop on std::threads, whose start, hand-out and join TSan sees;
# Debian's oneTBB and Embree are not built for TSan, so their internals
# cannot be checked and would report false races (TSan does not see their
# atomics). Embree still builds its BVHs on oneTBB threads; its accesses are
# not instrumented, so they neither report nor hide anything of ours.
# tests/threads/tsan-suppressions.txt lists what is suppressed, and why.
# Any report fails the job (halt_on_error). -O2, as fuzz.sh says why.
set -euo pipefail
cd "$(dirname "$0")/.."
build="${NIMBUS_TSAN_BUILD_DIR:-build-tsan}"
jobs="$(nproc 2>/dev/null || echo 2)"
if [ ! -f "$build/CMakeCache.txt" ]; then
  CC=clang-14 CXX=clang++-14 cmake -S . -B "$build" -G Ninja -DCMAKE_BUILD_TYPE=Debug \
    -DCMAKE_CXX_FLAGS="-O2 -g1" -DNIMBUS_SANITIZE_THREAD=ON \
    -DNIMBUS_BUILD_BENCH=OFF >/dev/null
fi
tests=(thread_tests editor_unit_tests)
cmake --build "$build" -j "$jobs" --target "${tests[@]}"
echo "tsan.sh: built in ${SECONDS} s"
export TSAN_OPTIONS="halt_on_error=1:abort_on_error=1:second_deadlock_stack=1:history_size=4:suppressions=$PWD/tests/threads/tsan-suppressions.txt"
for t in "${tests[@]}"; do
  echo "tsan.sh: $t under ThreadSanitizer"
  start=$SECONDS
  "$build/tests/$t" --gtest_brief=1 || { echo "tsan.sh: $t failed under ThreadSanitizer"; exit 1; }
  echo "tsan.sh: $t passed in $((SECONDS - start)) s"
done
echo "tsan.sh: no data races (${SECONDS} s)"
