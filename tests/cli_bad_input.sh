#!/usr/bin/env bash
# piezo-sim on bad input: one line on stderr, non-zero exit, no output files left behind.
set -u
bin=$1; src=$2; tmp=$(mktemp -d); fail=0
check() {  # name, expected substring, args...
  local name=$1 want=$2; shift 2
  "$bin" run "$@" --out "$tmp/out-$name" >"$tmp/stdout" 2>"$tmp/stderr"; rc=$?
  lines=$(wc -l <"$tmp/stderr")
  if [ $rc -eq 0 ] || [ "$lines" -ne 1 ] || ! grep -qF -- "$want" "$tmp/stderr" || [ -e "$tmp/out-$name/trace.csv" ]; then
    echo "FAIL $name: rc=$rc lines=$lines stderr=$(cat "$tmp/stderr")"; fail=1
  else
    echo "ok   $name: $(cat "$tmp/stderr")"
  fi
}
echo '{ "actuator": ' >"$tmp/broken.json"
check missing-file "cannot open file" "$tmp/none.json"
check invalid-json "invalid JSON" "$tmp/broken.json"
check unknown-key "did you mean 'm'" "$src/configs/default.json" --set actuator.mass=1
check wrong-unit "expected a capacitance" "$src/configs/default.json" --set actuator.C=9.6uH
check negative-mass "actuator.m: expected > 0" "$src/configs/default.json" --set actuator.m=-1
check nan "actuator.b" "$src/configs/default.json" --set 'actuator.b="nan"'
check out-of-range "chain.divider.ratio: expected <= 1" "$src/configs/default.json" --set chain.divider.ratio=3
check bad-set "--set expects path=value" "$src/configs/default.json" --set actuator.m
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
rm -rf "$tmp"
exit $fail
