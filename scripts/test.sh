#!/usr/bin/env bash
# The whole check, as CI runs it, each suite timed:
#   1. set-up (scripts/setup.sh --fuzz);
#   2. Release build (gcc) + every test;
#   3. one clang-14 build with AddressSanitizer + UndefinedBehaviorSanitizer for the tests, the
#      tools and the fuzz targets (libFuzzer's coverage instrumentation on the library and the fuzz
#      targets only): every test but those labelled slow and those listed below, then every fuzz
#      target for a bounded time.
# Both builds use -DPIEZO_FAST_BUILD=ON (precompiled headers; unity builds of the library, of each
# tool and of the test program) and Ninja when installed, the sanitizer build -O1 with line
# tables only. Usage: scripts/test.sh
#   PIEZO_FUZZ_SECONDS  seconds per fuzz target (default 15; two targets run at a time: the eight
#                       targets gave 8.6e5 executions in all at 10 s each on 2 cores, so 15 s keeps
#                       the total above 1e6)
#   PIEZO_JOBS          parallel jobs (default: the number of cores)
set -euo pipefail
cd "$(dirname "$0")/.."
jobs=${PIEZO_JOBS:-$(nproc)}
t0=$(date +%s); last=$t0; split=()
step() {
  local now; now=$(date +%s)
  [ -n "${current:-}" ] && split+=("$(printf '%-32s %4d s' "$current" $((now - last)))")
  current=$*; last=$now
  echo "== $* ($(date -u +%H:%M:%S))"
}
report() {
  local rc=$?
  step "$([ $rc -eq 0 ] && echo done || echo "FAILED (exit $rc)")"
  echo "== time per step:"; printf '   %s\n' "${split[@]}"
  echo "   total                            $(( $(date +%s) - t0 )) s"
}
trap report EXIT

step setup
scripts/setup.sh --fuzz

step "Release build"
scripts/build.sh
step "Release tests"
ctest --test-dir build --output-on-failure -j "$jobs"

step "ASan + UBSan build (clang-14)"
san_flags="-O1 -gline-tables-only"
source scripts/generator.sh
# shellcheck disable=SC2046
cmake -S . -B build-san $(cmake_generator build-san) -DCMAKE_BUILD_TYPE=RelWithDebInfo -DCMAKE_C_COMPILER=clang-14 -DCMAKE_CXX_COMPILER=clang++-14 \
  -DCMAKE_CXX_FLAGS_RELWITHDEBINFO="$san_flags" -DCMAKE_C_FLAGS_RELWITHDEBINFO="$san_flags" \
  -DPIEZO_SANITIZE=address,undefined -DPIEZO_BUILD_FUZZ=ON -DPIEZO_BUILD_BENCH=OFF -DPIEZO_BUILD_SLOW_TESTS=OFF -DPIEZO_FAST_BUILD=ON >/dev/null
cmake --build build-san -j "$jobs"
step "ASan + UBSan tests"
# Not under the sanitizers (the Release job runs them): the tests labelled slow (not even built
# there), and these, which repeat code paths that shorter tests already take under the
# sanitizers, each 20 s to 2 min there (the thread- and shard-independence of a thousand
# variants, a replayed full run, the robust boxes, the every-family verdict and the winner's
# independent ZOH check of tune, the synthetic-capture round trip of the fit, the CLI scripts
# that run whole tunes and fits). The rest of tune_test and tune_verdict_test, fit_test,
# identify_test (time base, priors, joint fits), codegen_test and cli_bad_input keep those paths
# under the sanitizers.
san_skip='^(Driven\.ReplayingCase2OpenAmplifierVoltageReproducesItsRun|Batch\.ThousandNoisyVariantsSameBytesForAnyThreadCountAndShards'
san_skip+='|Tune\.RobustNotchIsStableOnTheWholeElevenByElevenGrid|TuneVerdict\.RobustBoxIsCoSimulatedOnEveryCornerAndIsThreadIndependent'
san_skip+='|Tune\.AutoRanksTheFamiliesAndExplainsEachRejection|TuneVerdict\.EveryFamilyThatMeetsDoesSoInTheFullCoSimulation'
san_skip+='|TuneVerdict\.WinnerSwitchingTimeAgreesWithAnIndependentExactZohModel|Identify\.SyntheticCaptureRoundTrip'
san_skip+='|IdentifyEdge\.OneLsbFlickerFits|tune_cli|code_in_loop_cli|cli_fit)$'
ASAN_OPTIONS=detect_leaks=1:abort_on_error=1:strict_string_checks=1 UBSAN_OPTIONS=halt_on_error=1:print_stacktrace=1 \
  ctest --test-dir build-san --output-on-failure -j "$jobs" -LE slow -E "$san_skip"

step fuzzing
PIEZO_FUZZ_BUILD_DIR=build-san scripts/fuzz.sh "${PIEZO_FUZZ_SECONDS:-15}"
