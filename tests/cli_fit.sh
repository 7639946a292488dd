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

# --- the README's example on the capture the repository ships (data/scope), run from the source
# tree as a fresh clone would: every parameter within 1 % of the values it was made with
# (data/scope/ppa40l-example.json: C 9.2 uF, T 26.5 N/V, m 0.75 kg, k 85 N/um, b 650 N s/m)
(cd "$src" && "$fit" data/scope/ppa40l-example.keysight.csv --fix R=1ohm --json) >"$tmp/ex.json" 2>"$tmp/ex.err"; rc=$?
if [ $rc -eq 0 ] && python3 - "$tmp/ex.json" <<'PY'
import json, sys
j = json.load(open(sys.argv[1]))
t = {'C': 9.2e-6, 'T': 26.5, 'm': 0.75, 'k': 85e6, 'b': 650}
err = {k: j['params'][k]['value'] / v - 1 for k, v in t.items()}
print('ok   README example data/scope/ppa40l-example.keysight.csv:', ' '.join('%s %+.2f %%' % (k, 100 * e) for k, e in err.items()))
sys.exit(0 if all(abs(e) < 0.01 for e in err.values()) else 1)
PY
then :; else echo "FAIL README example: rc=$rc $(cat "$tmp/ex.err") $(head -c 300 "$tmp/ex.json")"; fail=1; fi

# --- piezo-sim run --scope-export in each layout, fitted back by piezo-fit (per-channel files grouped)
for f in plain semicolon tek tds keysight rigol lecroy siglent; do
  "$sim" run "$src/data/scope/ppa40l-example.json" --out "$tmp/exp-$f" --scope-export $f --scope-window -0.3ms:1.5ms >"$tmp/exp.out" 2>"$tmp/exp.err"; rc=$?
  files=$(ls "$tmp/exp-$f"/* | grep -v -e /trace.csv -e /metrics.json -e /manifest.json)
  "$fit" $files --fix R=1ohm --json >"$tmp/expfit.json" 2>"$tmp/expfit.err"; rc2=$?
  if [ $rc -eq 0 ] && [ $rc2 -eq 0 ] && python3 -c "import json,sys; j=json.load(open('$tmp/expfit.json')); sys.exit(0 if abs(j['params']['k']['value']/85e6-1) < 0.01 else 1)"; then
    echo "ok   scope export $f ($(echo $files | wc -w) files) fitted back: k within 1 %"
  else echo "FAIL scope export $f: rc=$rc rc2=$rc2 $(cat "$tmp/exp.err" "$tmp/expfit.err")"; fail=1; fi
done
"$fit" "$cap" --fix R=1ohm --prior 'k=90N/um±5%' >"$tmp/prior.out" 2>"$tmp/prior.err"; rc=$?
if [ $rc -eq 0 ] && grep -q "k   prior 90 MN/m +- 4.5 MN/m (5 %)   posterior" "$tmp/prior.out" && grep -q "strongest correlation r(k, m)" "$tmp/prior.out"; then
  echo "ok   --prior k=90N/um±5%: $(grep 'strongest correlation' "$tmp/prior.out")"
else echo "FAIL --prior: rc=$rc $(cat "$tmp/prior.err") $(head -c 400 "$tmp/prior.out")"; fail=1; fi

# --- loading curve: x = (T/k) V on a slow ramp 0 -> 150 V, T = 27 N/V, k = 90 N/um, 8 mV/um
awk 'BEGIN{print "time_s,v_piezo,v_sensor"; for(i=0;i<=1000;i++){t=i*1e-3; v=0.15*i; printf "%.6g,%.6g,%.9g\n", t, v, 8e3*27/90e6*v}}' >"$tmp/ramp.csv"
out=$("$fit" loading-curve "$tmp/ramp.csv" --input CH1 --displacement CH2 --k 90N/um --json 2>"$tmp/lc.err"); rc=$?
if [ $rc -eq 0 ] && python3 -c "import json,sys; j=json.loads('''$out'''); sys.exit(0 if abs(j['T_em']['value']-27) < 1e-4 else 1)"; then
  echo "ok   loading-curve: T_em = 27 N/V from the slope"
else echo "FAIL loading-curve: rc=$rc $out $(cat "$tmp/lc.err")"; fail=1; fi

# --- loading curve with hysteresis: T_em and four MRC elements from the synthetic loop of
# scripts/make_hysteresis_data.py (loop width 5.209 um, T 27 N/V); the fitted scenario runs as it is
lc="$src/data/hysteresis/loading-curve.csv"
out=$("$fit" loading-curve "$lc" --input CH1 --displacement CH2 --k 90N/um --hysteresis maxwell:4 --out "$tmp/hyst" --json 2>"$tmp/hy.err"); rc=$?
echo "$out" >"$tmp/hy.json"
if [ $rc -eq 0 ] && python3 -c "
import json,sys
j=json.load(open('$tmp/hy.json')); h=j['hysteresis']; t=json.load(open('$src/data/hysteresis/loading-curve-truth.json'))
f=json.load(open('$tmp/hyst/fitted.json'))
ok = abs(h['loop_width_m']/t['loop_width_m']-1) < 0.10 and abs(j['T_em']['value']/27-1) < 0.03 and len(h['elements']) == 4
ok = ok and f['actuator']['hysteresis']['model'] == 'maxwell' and len(f['actuator']['hysteresis']['elements']) == 4
sys.exit(0 if ok else 1)" && "$sim" run "$tmp/hyst/fitted.json" --out "$tmp/hyst-run" >/dev/null 2>"$tmp/hy-run.err"; then
  echo "ok   loading-curve --hysteresis maxwell:4: loop width and T recovered, fitted.json runs"
else echo "FAIL loading-curve --hysteresis: rc=$rc $out $(cat "$tmp/hy.err" "$tmp/hy-run.err" 2>/dev/null)"; fail=1; fi
"$fit" loading-curve "$lc" --input CH1 --displacement CH2 --hysteresis maxwell:0 --out "$tmp/hyst-bad" >/dev/null 2>"$tmp/hb.err"; rc=$?
if [ $rc -eq 1 ] && [ "$(wc -l <"$tmp/hb.err")" -eq 1 ] && grep -qF "expected maxwell:N" "$tmp/hb.err" && [ ! -e "$tmp/hyst-bad" ]; then
  echo "ok   loading-curve --hysteresis maxwell:0: $(cat "$tmp/hb.err")"
else echo "FAIL loading-curve --hysteresis maxwell:0: rc=$rc $(cat "$tmp/hb.err")"; fail=1; fi

# --- the transient fit accepts a scenario with H(q) (fixed from the loading curve) and fits the
# rest; the shared capture was made without H, so the fit says the model misses it (exit 2)
"$fit" "$cap" --fix R=1ohm --config "$tmp/hyst/fitted.json" --json >"$tmp/hfit.json" 2>"$tmp/hfit.err"; rc=$?
if { [ $rc -eq 0 ] || [ $rc -eq 2 ]; } && python3 -c "
import json,sys; j=json.load(open('$tmp/hfit.json')); sys.exit(0 if j['params']['k']['value'] > 0 else 1)"; then
  echo "ok   transient fit with hysteresis in the scenario: rc=$rc"
else echo "FAIL transient fit with hysteresis: rc=$rc $(cat "$tmp/hfit.err")"; fail=1; fi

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

# The library says the value is fixed (it names values, not flags); the tool puts --prior in front.
check prior-and-fix "--prior 'k=90N/um±5%': k is also fixed" "$cap" --fix k=90N/um --prior 'k=90N/um±5%'
check prior-not-free "k is not free" "$cap" --free C,T,m,b --prior 'k=90N/um+-5%'
check prior-syntax "--prior 'k=90N/um': expected NAME=VALUE" "$cap" --prior k=90N/um
check prior-twice "has a prior already" "$cap" --prior 'k=90N/um+-5%' --prior 'k=88N/um+-5%'
# a 50-sample gap 2 ms after the edge (rows 5503..5552 removed): refused naming the time and the row
awk -F, 'NR < 5503 || NR > 5552' "$cap" >"$tmp/gap.csv"
check gap "gap.csv: row 5503: time jumps from" "$tmp/gap.csv"
"$fit" "$tmp/gap.csv" --fix R=1ohm --allow-gaps >"$tmp/gap.out" 2>"$tmp/gap.err"; rc=$?
if [ $rc -eq 0 ] && grep -q "the fit uses only row 3 to row 5502" "$tmp/gap.out"; then echo "ok   --allow-gaps: $(grep -o 'the time base has.*' "$tmp/gap.out")"
else echo "FAIL --allow-gaps: rc=$rc $(cat "$tmp/gap.err") $(grep warning "$tmp/gap.out")"; fail=1; fi
# an outlier stamp at t = 1000 s after the last row
{ cat "$cap"; echo "1.000000E+03,0.00000E+00,0.00000E+00,1.75781E-01,0.00000E+00"; } >"$tmp/outlier.csv"
check outlier-stamp "row 25003: time jumps from 9 ms to 1 ks" "$tmp/outlier.csv"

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
