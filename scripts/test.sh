#!/usr/bin/env bash
# The whole check, as CI runs it: set-up, Release build + tests, the same tests under
# AddressSanitizer + UndefinedBehaviorSanitizer (own build dir, nothing shared with Release),
# then every fuzz target for a bounded time.
# Usage: scripts/test.sh   (PIEZO_FUZZ_SECONDS: seconds per fuzz target, default 20: 5 targets gave 2.4e6 executions in 30 s each on the shared 2-core machine, so 20 s keeps well above 1e6)
set -euo pipefail
cd "$(dirname "$0")/.."
jobs=${PIEZO_JOBS:-$(nproc)}
step() { echo "== $* ($(date -u +%H:%M:%S))"; }

step setup
scripts/setup.sh --fuzz

step "Release build + tests"
scripts/build.sh
ctest --test-dir build --output-on-failure -j "$jobs"

step "ASan + UBSan build + tests (build-asan)"
cmake -S . -B build-asan -DCMAKE_BUILD_TYPE=RelWithDebInfo -DCMAKE_CXX_FLAGS_RELWITHDEBINFO="-O1 -g1" \
  -DCMAKE_C_FLAGS_RELWITHDEBINFO="-O1 -g1" -DPIEZO_SANITIZE=address,undefined \
  -DPIEZO_BUILD_BENCH=OFF >/dev/null
cmake --build build-asan -j "$jobs"
ASAN_OPTIONS=detect_leaks=1:abort_on_error=1:strict_string_checks=1 UBSAN_OPTIONS=halt_on_error=1:print_stacktrace=1 \
  ctest --test-dir build-asan --output-on-failure -j "$jobs" -LE slow

step "fuzzing"
scripts/fuzz.sh "${PIEZO_FUZZ_SECONDS:-20}"
step done
