#!/usr/bin/env bash
# piezo-fit from the command line: a fit of a shared capture whose fitted.json piezo-sim takes as
# it is, the loading-curve estimate on a synthetic ramp, and every class of bad input (one line on
# stderr, exit 1, nothing written).
set -u
fit=$1; sim=$2; src=$3; tune=${4:-}; tmp=$(mktemp -d); fail=0
cap="$src/../shared/data/scope/ppa40l-415g-tail150us.keysight.csv"

# --- a fit, its outputs, and piezo-sim on the fitted scenario
"$fit" "$cap" --fix R=1ohm --out "$tmp/fit" --json >"$tmp/fit.json" 2>"$tmp/fit.err"; rc=$?
k=$(python3 -c "import json; j=json.load(open('$tmp/fit.json')); print(j['params']['k']['value'])" 2>/dev/null)
if [ $rc -eq 0 ] && python3 -c "import sys; k=float('$k'); sys.exit(0 if abs(k/88e6-1) < 0.02 else 1)" 2>/dev/null \
   && [ -s "$tmp/fit/fit.json" ] && [ -s "$tmp/fit/residuals.csv" ] && [ -s "$tmp/fit/fitted.json" ] && [ -s "$tmp/fit/manifest.json" ]; then
  echo "ok   fit: k = $k N/m (true 88e6), fit.json residuals.csv fitted.json manifest.json"
else echo "FAIL fit: rc=$rc k=$k $(cat "$tmp/fit.err") $(ls -A "$tmp/fit" 2>/dev/null | tr '\n' ' ')"; fail=1; fi
"$sim" run "$tmp/fit/fitted.json" --out "$tmp/run" >/dev/null 2>"$tmp/run.err"; rc=$?
if [ $rc -eq 0 ] && [ -s "$tmp/run/trace.csv" ]; then echo "ok   piezo-sim run fitted.json"; else echo "FAIL piezo-sim run fitted.json: rc=$rc $(cat "$tmp/run.err")"; fail=1; fi
"$sim" analyze "$tmp/fit/fitted.json" --json >/dev/null 2>"$tmp/an.err"; rc=$?
if [ $rc -eq 0 ]; then echo "ok   piezo-sim analyze fitted.json (stable)"; else echo "FAIL piezo-sim analyze fitted.json: rc=$rc $(cat "$tmp/an.err")"; fail=1; fi

# --- capture -> fit -> tune -> simulate: piezo-tune takes fitted.json as its --config
if [ -n "$tune" ]; then
  "$tune" --config "$tmp/fit/fitted.json" --filter notch --target rise=300us --target undershoot=10% --out "$tmp/tune" >"$tmp/tune.out" 2>"$tmp/tune.err"; rc=$?
  "$sim" run "$tmp/tune/tuned.json" --out "$tmp/run2" >/dev/null 2>"$tmp/run2.err"; rc2=$?
  if [ $rc -eq 0 ] && [ $rc2 -eq 0 ] && [ -s "$tmp/run2/trace.csv" ]; then echo "ok   fit -> tune -> piezo-sim run"
  else echo "FAIL fit -> tune -> run: tune rc=$rc run rc=$rc2 $(tail -3 "$tmp/tune.out") $(cat "$tmp/tune.err" "$tmp/run2.err")"; fail=1; fi
fi

# --- loading curve: x = (T/k) V on a slow ramp 0 -> 150 V, T = 27 N/V, k = 90 N/um, 8 mV/um
awk 'BEGIN{print "time_s,v_piezo,v_sensor"; for(i=0;i<=1000;i++){t=i*1e-3; v=0.15*i; printf "%.6g,%.6g,%.9g\n", t, v, 8e3*27/90e6*v}}' >"$tmp/ramp.csv"
out=$("$fit" loading-curve "$tmp/ramp.csv" --input CH1 --displacement CH2 --k 90N/um --json 2>"$tmp/lc.err"); rc=$?
if [ $rc -eq 0 ] && python3 -c "import json,sys; j=json.loads('''$out'''); sys.exit(0 if abs(j['T_em']['value']-27) < 1e-4 else 1)"; then
  echo "ok   loading-curve: T_em = 27 N/V from the slope"
else echo "FAIL loading-curve: rc=$rc $out $(cat "$tmp/lc.err")"; fail=1; fi

# --- bad input: exit 1, one line naming the problem, the output folder not created
check() {  # name, expected substring, args...
  local name=$1 want=$2; shift 2
  "$fit" "$@" --out "$tmp/bad-$name" >"$tmp/stdout" 2>"$tmp/stderr"; rc=$?
  lines=$(wc -l <"$tmp/stderr")
  if [ $rc -ne 1 ] || [ "$lines" -ne 1 ] || ! grep -qF -- "$want" "$tmp/stderr" || [ -e "$tmp/bad-$name" ]; then
    echo "FAIL $name: rc=$rc lines=$lines left=$(ls -A "$tmp/bad-$name" 2>/dev/null | tr '\n' ' ') stderr=$(head -c 400 "$tmp/stderr")"; fail=1
  else echo "ok   $name: $(cat "$tmp/stderr")"; fi
}
awk -F, 'NR<=2{print; next} {$3="1.50000E+02"; print}' OFS=, "$cap" >"$tmp/flat.csv"
check missing-channel "no channel 'CH7' for the displacement" "$cap" --displacement CH7
check other-format "(Rigol header)" "$cap" --format rigol
check no-edge "no falling edge on CH2" "$tmp/flat.csv"
check window-outside "lies outside the capture" "$cap" --window 20ms:30ms
check bounds-exclude-start "bounds m: the start value" "$cap" --bounds m=1kg:2kg
check bad-gain "--sensor-gain '8mV'" "$cap" --sensor-gain 8mV
check bad-free "'q' is not an actuator parameter" "$cap" --free C,q
check missing-file "no-such.csv" "$tmp/no-such.csv"
check no-file "no capture file given"
check bad-fix "--fix 'R=1kg'" "$cap" --fix R=1kg
check fix-not-actuator "is not an actuator parameter" "$cap" --fix chain.sensor.gain=1
check two-roles "input and current name the same channel" "$cap" --input CH4
check same-file-twice "given twice" "$cap" "$cap"
awk -F, 'NR<=2 || $1+0 >= 5e-5' "$cap" >"$tmp/midedge.csv"
check starts-mid-edge "starts during the falling edge of CH2" "$tmp/midedge.csv"
awk -F, 'NR==7001{$4="1e308"}1' OFS=, "$cap" >"$tmp/huge.csv"
check overflow "beyond any plausible displacement" "$tmp/huge.csv"
check smoothing-too-long "longer than a tenth of the window" "$cap" --input-smoothing 1s
check window-inverted "starts after it ends" "$cap" --window :-0.1ms

# --- a fit that is not to be trusted (the drive taken from the function generator, CH1): exit 2
"$fit" "$cap" --fix R=1ohm --input CH1 >"$tmp/stdout" 2>"$tmp/stderr"; rc=$?
if [ $rc -eq 2 ] && grep -q "NOT TRUSTWORTHY" "$tmp/stdout"; then echo "ok   untrustworthy fit: exit 2, $(grep -m1 'NOT TRUSTWORTHY' "$tmp/stdout")"
else echo "FAIL untrustworthy fit: rc=$rc $(tail -2 "$tmp/stdout")"; fail=1; fi

# --- --version and --help
"$fit" --version >"$tmp/v" 2>&1; rc=$?
if [ $rc -eq 0 ] && grep -q '^piezo-fit (piezo-fms) [0-9]' "$tmp/v"; then echo "ok   --version: $(head -1 "$tmp/v")"; else echo "FAIL --version: $(cat "$tmp/v")"; fail=1; fi
"$fit" --help >"$tmp/h" 2>&1
if grep -q "^  piezo-fit capture.csv" "$tmp/h"; then echo "ok   --help has examples"; else echo "FAIL --help: no example"; fail=1; fi
rm -rf "$tmp"
exit $fail
