#!/usr/bin/env bash
# Builds every libFuzzer target tests/fuzz/fuzz_<name>.cpp (clang-14, ASan + UBSan) into
# build-fuzz (or $PIEZO_FUZZ_BUILD_DIR) and runs each for the given seconds on a scratch copy of
# tests/fuzz/corpus/<name>/, one target per core at a time.
# Prints executions per target and the total; exits non-zero on any finding (crash, leak, timeout,
# out of memory, sanitizer report), keeping the reproducer in <build>/findings/.
# Usage: scripts/fuzz.sh [seconds-per-target]   (default 30)
set -euo pipefail
cd "$(dirname "$0")/.."
secs=${1:-30}
jobs=${PIEZO_JOBS:-$(nproc)}
CXX_FUZZ=${CXX_FUZZ:-clang++-14}
CC_FUZZ=${CC_FUZZ:-clang-14}
command -v "$CXX_FUZZ" >/dev/null || { echo "fuzz: $CXX_FUZZ not found (scripts/setup.sh --fuzz installs clang-14, libclang-rt-14-dev and libomp-14-dev)" >&2; exit 1; }

names=()
for f in tests/fuzz/fuzz_*.cpp; do
  n=$(basename "$f" .cpp); names+=("${n#fuzz_}")
done
[ ${#names[@]} -gt 0 ] || { echo "fuzz: no targets in tests/fuzz" >&2; exit 1; }

# PIEZO_FUZZ_BUILD_DIR: a build dir already configured with -DPIEZO_BUILD_FUZZ=ON (scripts/test.sh
# shares its sanitizer build with the tests); otherwise build-fuzz is configured here.
build=${PIEZO_FUZZ_BUILD_DIR:-build-fuzz}
if [ ! -f "$build/CMakeCache.txt" ]; then
  cmake -S . -B "$build" -DCMAKE_BUILD_TYPE=RelWithDebInfo -DCMAKE_CXX_FLAGS_RELWITHDEBINFO="-O1 -gline-tables-only" \
    -DCMAKE_C_FLAGS_RELWITHDEBINFO="-O1 -gline-tables-only" -DCMAKE_C_COMPILER="$CC_FUZZ" -DCMAKE_CXX_COMPILER="$CXX_FUZZ" \
    -DPIEZO_BUILD_FUZZ=ON -DPIEZO_SANITIZE=address,undefined -DPIEZO_BUILD_TESTS=OFF -DPIEZO_BUILD_BENCH=OFF \
    -DPIEZO_BUILD_APPS=OFF -DPIEZO_FAST_BUILD=ON >/dev/null
fi
grep -q '^PIEZO_BUILD_FUZZ:BOOL=ON' "$build/CMakeCache.txt" || { echo "fuzz: $build is not configured with -DPIEZO_BUILD_FUZZ=ON" >&2; exit 1; }
cmake --build "$build" -j "$jobs" --target "${names[@]/#/fuzz_}" >/dev/null

scratch=$(mktemp -d)
trap 'rm -rf "$scratch"' EXIT
mkdir -p "$build/findings"
total=0; failed=0
export ASAN_OPTIONS=${ASAN_OPTIONS:-detect_leaks=1:abort_on_error=1}
export UBSAN_OPTIONS=${UBSAN_OPTIONS:-halt_on_error=1:print_stacktrace=1}
# One target per core at a time; each reports into its own log, read in name order afterwards.
run_one() {
  local n=$1 corpus="$scratch/$1" rc=0
  mkdir -p "$corpus"
  [ -d "tests/fuzz/corpus/$n" ] && cp -r "tests/fuzz/corpus/$n/." "$corpus/"
  "$build/fuzz/fuzz_$n" -max_total_time="$secs" -timeout=10 -rss_limit_mb=2048 -max_len=8192 \
    -print_final_stats=1 -artifact_prefix="$build/findings/$n-" "$corpus" >"$scratch/$n.log" 2>&1 || rc=$?
  echo "$rc" >"$scratch/$n.rc"
}
running=0
for n in "${names[@]}"; do
  run_one "$n" &
  running=$((running + 1))
  if [ "$running" -ge "$jobs" ]; then wait -n || true; running=$((running - 1)); fi
done
wait
for n in "${names[@]}"; do
  log="$scratch/$n.log"; rc=$(cat "$scratch/$n.rc" 2>/dev/null || echo 1)
  execs=$(sed -n 's/^stat::number_of_executed_units: *//p' "$log" | tail -1)
  execs=${execs:-0}
  total=$((total + execs))
  if [ "$rc" -ne 0 ]; then
    failed=1
    echo "fuzz: $n: FINDING (exit $rc) after $execs executions; reproducer in $build/findings/:"
    grep -E "ERROR|runtime error|SUMMARY|Test unit written" "$log" | head -5 | sed 's/^/  /'
  else
    printf 'fuzz: %-12s %10d executions in %ss, corpus %d files\n' "$n" "$execs" "$secs" "$(ls "$scratch/$n" | wc -l)"
  fi
done
printf 'fuzz: total    %10d executions over %d targets\n' "$total" "${#names[@]}"
exit $failed
