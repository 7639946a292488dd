#!/usr/bin/env bash
# piezo-sim on bad input: one line on stderr, non-zero exit, no output files left behind.
set -u
bin=$1; src=$2; tmp=$(mktemp -d); fail=0
check_cmd() {  # subcommand, file it must not leave behind, name, expected substring, args...
  local sub=$1 artefact=$2 name=$3 want=$4; shift 4
  "$bin" "$sub" "$@" --out "$tmp/$sub-$name" >"$tmp/stdout" 2>"$tmp/stderr"; rc=$?
  lines=$(wc -l <"$tmp/stderr")
  if [ $rc -eq 0 ] || [ "$lines" -ne 1 ] || ! grep -qF -- "$want" "$tmp/stderr" || [ -e "$tmp/$sub-$name/$artefact" ]; then
    echo "FAIL $sub $name: rc=$rc lines=$lines stderr=$(cat "$tmp/stderr")"; fail=1
  else
    echo "ok   $sub $name: $(cat "$tmp/stderr")"
  fi
}
check() { check_cmd run trace.csv "$@"; }
check_analyze() { check_cmd analyze analysis.json "$@"; }
echo '{ "actuator": ' >"$tmp/broken.json"
check missing-file "cannot open file" "$tmp/none.json"
check invalid-json "invalid JSON" "$tmp/broken.json"
check unknown-key "did you mean 'm'" "$src/configs/default.json" --set actuator.mass=1
check wrong-unit "expected a capacitance" "$src/configs/default.json" --set actuator.C=9.6uH
check negative-mass "actuator.m: expected > 0" "$src/configs/default.json" --set actuator.m=-1
check nan "actuator.b" "$src/configs/default.json" --set 'actuator.b="nan"'
check out-of-range "chain.divider.ratio: expected <= 1" "$src/configs/default.json" --set chain.divider.ratio=3
check bad-set "--set expects path=value" "$src/configs/default.json" --set actuator.m
check computation-delay "controller.computation_delay: expected 0 <= delay <= one sample" "$src/configs/default.json" --set controller.computation_delay=30us
check drive-file "cannot open file" "$src/configs/default.json" --set 'reference={"type":"drive","file":"no-such-drive.csv"}'
check at-without-drive "reference.at: applies to a drive reference only" "$src/configs/default.json" --set reference.at=terminals
check drive-at "reference.at" "$src/configs/default.json" --set 'reference={"type":"drive","file":"x.csv","at":"probe"}'
# An unstable loop stops early with status diverged and exit code 2.
"$bin" run "$src/configs/default.json" --out "$tmp/div" --json --set 'controller.tf="5 (z-0.7)/(z-1)"' \
  --set chain.dac.bits=0 --set chain.adc.bits=0 --set chain.amplifier.v_out_min=-1e4 \
  --set chain.amplifier.v_out_max=1e4 --set chain.amplifier.i_source_max=0 --set chain.amplifier.i_sink_max=0 \
  >"$tmp/div.json" 2>"$tmp/div.err"; rc=$?
if [ $rc -ne 2 ] || ! grep -q '"status":"diverged"' "$tmp/div.json"; then
  echo "FAIL diverged: rc=$rc $(cat "$tmp/div.err")"; fail=1
else
  echo "ok   diverged: $(cat "$tmp/div.err")"
fi

# piezo-sim analyze: the same contract (one line, non-zero exit, no analysis.json left behind).
d=$src/configs/dissertation
check_analyze unknown-method "unknown discretisation method 'euler' (expected tustin, zoh or matched)" "$d/table4.3-notch.json" --discretize euler
check_analyze improper-tf "improper" "$d/table4.3-notch.json" --set 'controller.tf="(z^2-1)/(z-1)"'
check_analyze zero-sample-rate "controller.sample_rate" "$d/table4.3-notch.json" --set controller.sample_rate=0
check_analyze bad-prewarp "prewarp frequency must be in" "$d/table4.3-notch.json" --prewarp 30kHz
check_analyze prewarp-unit "--prewarp" "$d/table4.3-notch.json" --prewarp 3us
check_analyze continuous-delay "no rational continuous equivalent" "$src/configs/dissertation/ch5-case2-notch.json" --continuous
check_analyze bad-config-method "analysis.discretize" "$d/table4.3-notch.json" --set analysis.discretize=euler
check_analyze unknown-flag "--bogus" "$d/table4.3-notch.json" --bogus
# An unstable loop is analysed (all outputs written) and reported with exit code 3.
"$bin" analyze "$d/table4.3-integrator.json" --out "$tmp/unstable" --json >"$tmp/u.json" 2>"$tmp/u.err"; rc=$?
if [ $rc -ne 3 ] || ! grep -q '"stable":false' "$tmp/u.json" || [ ! -s "$tmp/unstable/analysis.json" ]; then
  echo "FAIL analyze unstable: rc=$rc $(cat "$tmp/u.err")"; fail=1
else
  echo "ok   analyze unstable: exit 3, stable=false"
fi
rm -rf "$tmp"
exit $fail
