#!/usr/bin/env bash
# Issue 23 (hardening, round 2) from the command line: every option range-checked at the edge,
# --plot checked before any work, merge and memory refusals in one line, and piezo-fit removing
# only what its own earlier run wrote (its manifest says so).
# Usage: cli_hardening23.sh <piezo-sim> <piezo-sweep> <piezo-fit> <repository root> [piezo-tune]
set -u
sim=$1; sweep=$2; fit=$3; src=$4; tune=${5:-}; tmp=$(mktemp -d); fail=0
trap 'rm -rf "$tmp"' EXIT
notch=$src/configs/dissertation/table4.3-notch.json
cap="$src/../shared/data/scope/ppa40l-415g-tail150us.keysight.csv"
# The fits below check what is printed and which files are kept, not the estimate: one free
# parameter over the first millisecond (0.05 s in Release, seconds under the sanitizers, where the
# full four-parameter fit of the 25 000-row capture takes minutes; tests/cli_fit.sh checks that).
quick=(--free m --nuisance none --window :1ms)
refused() {  # name, expected substring, output folder that must not exist, command...
  local name=$1 want=$2 out=$3; shift 3
  "$@" >"$tmp/stdout" 2>"$tmp/stderr"; rc=$?
  if [ $rc -ne 1 ] || [ "$(wc -l <"$tmp/stderr")" -ne 1 ] || ! grep -qF -- "$want" "$tmp/stderr" || { [ -n "$out" ] && [ -e "$out" ]; }; then
    echo "FAIL $name: rc=$rc stderr=$(head -c 400 "$tmp/stderr") left=$(ls -A "$out" 2>/dev/null | tr '\n' ' ')"; fail=1
  else echo "ok   $name: $(cat "$tmp/stderr")"; fi
}

# Item 1: a plan past the memory bound is refused before it starts, with the bound.
refused grid-5e7-threads "more than the bound of 1 GiB" "$tmp/g" \
  "$sweep" grid "$notch" --param m=50%:150%:5000 --param k=50%:150%:10000 --threads 100000 --out "$tmp/g"
# Item 4: rk4 steps below the floor.
for step in 1ps 1e-300s; do
  refused "rk4-$step" "simulation.max_step: rk4 with a" "$tmp/rk4" \
    "$sim" run "$src/configs/default.json" --set simulation.integrator=rk4 --set simulation.max_step=$step --out "$tmp/rk4"
done
# Item 11: negative and wrapping values are refused, not taken as "not given" or 2^64-1.
refused analyze-delay "--delay: " "$tmp/an" "$sim" analyze "$notch" --delay -5 --out "$tmp/an"
refused analyze-points "--points: " "$tmp/an" "$sim" analyze "$notch" --points -3 --out "$tmp/an"
for seed in -1 18446744073709551616 1e3; do
  refused "mc-seed-$seed" "--seed '$seed': expected a whole number 0..18446744073709551615" "$tmp/mc" \
    "$sweep" montecarlo "$notch" --dist 'm=normal(0.8kg,5%)' --samples 3 --seed "$seed" --out "$tmp/mc"
  refused "fit-seed-$seed" "--seed '$seed': expected a whole number" "$tmp/fit" "$fit" "$cap" --seed "$seed" --out "$tmp/fit"
done
refused mc-samples "--samples: expected 1..5e7, got -5" "$tmp/mc" \
  "$sweep" montecarlo "$notch" --dist 'm=normal(0.8kg,5%)' --samples -5 --out "$tmp/mc"
refused sweep-threads "--threads: expected >= 0" "$tmp/t" "$sweep" grid "$notch" --param m=50%:150%:2 --threads -2 --out "$tmp/t"
# Item 12: one parameter or controller under two names.
refused grid-alias "actuator.m is given twice" "$tmp/al" "$sweep" grid "$notch" --param m=50%:150%:2 --param actuator.m=0.5kg:1kg:2 --out "$tmp/al"
refused bounds-twice "m already has a box" "$tmp/b" "$fit" "$cap" --bounds m=0.5kg:1kg --bounds m=0.85kg:0.9kg --out "$tmp/b"
refused bounds-alias "m already has a box" "$tmp/b" "$fit" "$cap" --bounds m=0.5kg:1kg --bounds actuator.m=50%:150% --out "$tmp/b"
refused controllers-stacks "ch7-stacks-sequential.json" "$tmp/c" \
  "$sweep" sensitivity "$notch" --params m --controllers "$src/configs/dissertation/ch7-stacks-sequential.json" --out "$tmp/c"
refused controllers-twice "a controller named table4.3-lag is already given" "$tmp/c" \
  "$sweep" sensitivity "$notch" --params m --controllers "$src/configs/dissertation/table4.3-lag.json,$src/configs/dissertation/table4.3-lag.json" --out "$tmp/c"
# Item 8's shape for every range: a % range of a zero nominal value.
refused grid-zero-nominal "needs a nonzero nominal value" "$tmp/z" "$sweep" grid "$notch" --param chain.sensor.bandwidth=50%:150%:3 --out "$tmp/z"
# Item 13: --plot without gnuplot writes nothing (PATH without gnuplot).
nogp=$tmp/nogp; mkdir -p "$nogp"
refused plot-sim-run "--plot needs gnuplot" "$tmp/p1" env PATH="$nogp" "$sim" run "$notch" --plot --out "$tmp/p1"
refused plot-analyze "--plot needs gnuplot" "$tmp/p2" env PATH="$nogp" "$sim" analyze "$notch" --plot --out "$tmp/p2"
refused plot-sweep "--plot needs gnuplot" "$tmp/p3" env PATH="$nogp" "$sweep" grid "$notch" --param m=50%:150%:2 --plot --out "$tmp/p3"
refused plot-fit "--plot needs gnuplot" "$tmp/p4" env PATH="$nogp" "$fit" "$cap" --plot --out "$tmp/p4"
[ -n "$tune" ] && refused plot-tune "--plot needs gnuplot" "$tmp/p5" \
  env PATH="$nogp" "$tune" --config "$notch" --target rise=250us --plot --out "$tmp/p5"
# Item 15: range checks.
refused loading-curve-k "--k '1e300N/m': expected 0 < k <= 1e6 N/um" "" "$fit" loading-curve "$cap" --k 1e300N/m
# Item 14: a stacks run past the work bound is refused with its estimate, before it starts.
refused stacks-work "state-steps of work (about 16 min; limit 2e+09)" "$tmp/st" \
  "$sim" run "$src/configs/dissertation/ch7-stacks-sequential.json" --set stacks.count=64 --set stacks.elements=312 \
  --set stacks.trigger.delay=10us --set simulation.output_dt=10ns --out "$tmp/st"
# Item 16: messages that name the value.
refused set-negative-index "[-1] is a list index, but controller.sections is not in this config" "$tmp/ix" \
  "$sim" run "$notch" --set 'controller.sections[-1].frequency=1kHz' --out "$tmp/ix"
if "$sim" config "$src/configs/dissertation/ch7-stacks-sequential.json" --params --set stacks.count=7 >"$tmp/params" 2>"$tmp/stderr" \
   && grep -q '^stacks.count  *7$' "$tmp/params"; then echo "ok   config --params of a stacks scenario"
else echo "FAIL config --params stacks: $(cat "$tmp/stderr")"; fail=1; fi
# Item 15: a fixed zero damping prints no relative error of zero.
"$fit" "$cap" --fix R=1ohm --fix b=0 --free m,k --nuisance none --window :1ms >"$tmp/fitb" 2>"$tmp/stderr"
if grep -qiE '(-nan|\(nan| nan)' "$tmp/fitb" || ! grep -q 'damping ratio' "$tmp/fitb"; then echo "FAIL fix-b0: $(grep -i 'damping' "$tmp/fitb") $(cat "$tmp/stderr")"; fail=1
else echo "ok   fix b=0: $(grep -o 'damping ratio [^,]*' "$tmp/fitb")"; fi
# Item 16: control bytes are escaped when echoed.
"$sim" run "$notch" --set $'actuator.m\e[31m=1kg' --out "$tmp/esc" >/dev/null 2>"$tmp/stderr"
if grep -q $'\e' "$tmp/stderr" || ! grep -qF '\x1b' "$tmp/stderr"; then echo "FAIL escape: $(cat -v "$tmp/stderr")"; fail=1
else echo "ok   escape: $(cat "$tmp/stderr")"; fi

# Item 3: merge checks what it joins (CRLF, another shard's rows, an edit, --out among the inputs).
args=(sensitivity "$notch" --params m,k,T --range 50%:150% --steps 2)
"$sweep" "${args[@]}" --out "$tmp/whole" >/dev/null 2>&1
for i in 1 2 3; do "$sweep" "${args[@]}" --shard $i/3 --out "$tmp/s$i" >/dev/null 2>&1; done
cp -r "$tmp/s2" "$tmp/crlf"; sed -i 's/$/\r/' "$tmp/crlf/results.csv"
refused merge-crlf "CRLF line ending" "$tmp/m1" "$sweep" merge "$tmp/s1" "$tmp/crlf" "$tmp/s3" --out "$tmp/m1"
cp -r "$tmp/s3" "$tmp/other"; cp "$tmp/s2/results.csv" "$tmp/other/results.csv"
refused merge-other-rows "(the shard holds rows 4..5 in order)" "$tmp/m2" "$sweep" merge "$tmp/s1" "$tmp/s2" "$tmp/other" --out "$tmp/m2"
cp -r "$tmp/s2" "$tmp/edit"; sed -i '2s/,0,/,1,/' "$tmp/edit/results.csv"
refused merge-edit "content hash" "$tmp/m3" "$sweep" merge "$tmp/s1" "$tmp/edit" "$tmp/s3" --out "$tmp/m3"
cp -r "$tmp/s2" "$tmp/s2-copy"
refused merge-out-is-input "is one of the shards it reads" "" "$sweep" merge "$tmp/s1" "$tmp/s2" "$tmp/s3" --out "$tmp/s2"
cmp -s "$tmp/s2/results.csv" "$tmp/s2-copy/results.csv" || { echo "FAIL merge-out-is-input: the shard was changed"; fail=1; }
"$sweep" merge "$tmp/s3" "$tmp/s1" "$tmp/s2" --out "$tmp/merged" >/dev/null
for f in results.csv results.json summary.txt run.json poles.csv; do
  cmp -s "$tmp/whole/$f" "$tmp/merged/$f" || { echo "FAIL merge: $f differs from the unsharded run"; fail=1; }
done
echo "ok   merge of verified shards = unsharded run"

# Item 6: piezo-fit removes only files its own earlier run wrote (listed in its manifest).
mkdir -p "$tmp/fo"
echo mine >"$tmp/fo/fit.png"; echo mine >"$tmp/fo/fitted-capture2.json"
"$fit" "$cap" --fix R=1ohm "${quick[@]}" --out "$tmp/fo" >/dev/null 2>&1
if [ "$(cat "$tmp/fo/fit.png")" != mine ] || [ "$(cat "$tmp/fo/fitted-capture2.json")" != mine ]; then
  echo "FAIL fit-keeps-user-files: $(ls -A "$tmp/fo" | tr '\n' ' ')"; fail=1
else echo "ok   fit keeps the user's fit.png and fitted-capture2.json"; fi
if command -v gnuplot >/dev/null; then
  rm "$tmp/fo/fit.png"
  "$fit" "$cap" --fix R=1ohm "${quick[@]}" --out "$tmp/fo" --plot >/dev/null 2>&1
  grep -q '"fit.png"' "$tmp/fo/manifest.json" || { echo "FAIL fit --plot: fit.png not in the manifest"; fail=1; }
  "$fit" "$cap" --fix R=1ohm "${quick[@]}" --out "$tmp/fo" >/dev/null 2>&1
  if [ -e "$tmp/fo/fit.png" ] || [ "$(cat "$tmp/fo/fitted-capture2.json")" != mine ]; then
    echo "FAIL fit-removes-own-plot: $(ls -A "$tmp/fo" | tr '\n' ' ')"; fail=1
  else echo "ok   fit removes its own earlier fit.png, keeps the rest"; fi
fi
exit $fail
