#!/usr/bin/env bash
# piezo-sim on bad input: one line on stderr, non-zero exit, no output files left behind.
set -u
bin=$1; src=$2; tune=${3:-}; sweep=${4:-}; tmp=$(mktemp -d); fail=0
now_ms() { echo $(( $(date +%s%N) / 1000000 )); }
check_cmd() {  # subcommand, file it must not leave behind, name, expected substring, args...
  # Contract: exit 1, one line on stderr containing `want`, within 2 s, and the output folder
  # neither created nor left with the artefact or any temporary.
  local sub=$1 artefact=$2 name=$3 want=$4; shift 4
  local t0; t0=$(now_ms)
  "$bin" "$sub" "$@" --out "$tmp/$sub-$name" >"$tmp/stdout" 2>"$tmp/stderr"; rc=$?
  local ms=$(( $(now_ms) - t0 ))
  lines=$(wc -l <"$tmp/stderr")
  if [ $rc -ne 1 ] || [ "$lines" -ne 1 ] || ! grep -qF -- "$want" "$tmp/stderr" || [ -e "$tmp/$sub-$name" ] || [ $ms -gt 2000 ]; then
    echo "FAIL $sub $name: rc=$rc lines=$lines ${ms}ms left=$(ls -A "$tmp/$sub-$name" 2>/dev/null | tr '\n' ' ') stderr=$(head -c 400 "$tmp/stderr")"; fail=1
  else
    echo "ok   $sub $name (${ms} ms): $(cat "$tmp/stderr")"
  fi
}
check() { check_cmd run trace.csv "$@"; }
check_analyze() { check_cmd analyze analysis.json "$@"; }
echo '{ "actuator": ' >"$tmp/broken.json"
check missing-file "cannot open file" "$tmp/none.json"
# --scope-export: a layout, a window, a scale per division; lumped runs only
check scope-auto "--scope-export: expected a layout" "$src/data/scope/ppa40l-example.json" --scope-export auto
check scope-format "--scope-export: unknown scope format 'scopey'" "$src/data/scope/ppa40l-example.json" --scope-export scopey
check scope-window "--scope-window '1ms': expected T0:T1" "$src/data/scope/ppa40l-example.json" --scope-export tek --scope-window 1ms
check scope-window-order "--scope-window '2ms:1ms': the start is not before the end" "$src/data/scope/ppa40l-example.json" --scope-export tek --scope-window 2ms:1ms
check scope-per-div "--scope-per-div 'CH9=1V': expected CHn=VALUE with n in 1..4" "$src/data/scope/ppa40l-example.json" --scope-export tek --scope-per-div CH9=1V
check scope-per-div-unit "--scope-per-div 'CH2=1A'" "$src/data/scope/ppa40l-example.json" --scope-export tek --scope-per-div CH2=1A
check scope-noise "scope export: noise -1 LSB outside 0..100" "$src/data/scope/ppa40l-example.json" --scope-export tek --scope-noise -1
check scope-stacks "is a multi-stack scenario; the export records a lumped run" "$src/configs/dissertation/ch7-stacks-sequential.json" --scope-export tek
check scope-empty-window "--scope-window holds fewer than two samples of the run" "$src/data/scope/ppa40l-example.json" --scope-export tek --scope-window 100s:200s
check invalid-json "invalid JSON" "$tmp/broken.json"
check unknown-key "did you mean 'm'" "$src/configs/default.json" --set actuator.mass=1
check wrong-unit "expected a capacitance" "$src/configs/default.json" --set actuator.C=9.6uH
check negative-mass "actuator.m: expected > 0" "$src/configs/default.json" --set actuator.m=-1
check nan "actuator.b" "$src/configs/default.json" --set 'actuator.b="nan"'
check out-of-range "chain.divider.ratio: expected <= 1" "$src/configs/default.json" --set chain.divider.ratio=3
# The library names the value (an override of the config), not the flag that gave it.
check bad-set "actuator.m: an override expects path=value" "$src/configs/default.json" --set actuator.m
# Chapter 7 hardware (issue 12, item 8): one line naming the field, exit 1.
check branch-negative-r "chain.branches[0].resistance: expected > 0 Ohm, got -1 Ohm" "$src/configs/dissertation/ch7-branch-on.json" --set 'chain.branches[0].resistance=-1Ohm'
check branch-late "chain.branches[0].delay: 5 ms is not within the simulation (t_end 2.5 ms)" "$src/configs/dissertation/ch7-branch-on.json" --set 'chain.branches[0].delay=5ms'
check driver-kind "chain.driver: expected one of" "$src/configs/dissertation/ch7-branch-on.json" --set chain.driver=battery
B7=$src/configs/dissertation/ch7-branch-on.json
check branch-zero-r "ch7-branch-on.json: chain.branches[0].resistance: expected > 0 Ohm, got 0 Ohm" "$B7" --set 'chain.branches[0].resistance=0'
check branch-negative-delay "chain.branches[0].delay: expected >= 0 s, got -1 us" "$B7" --set 'chain.branches[0].delay=-1us'
check branch-short-run "chain.branches[0].delay: 15 us is not within the simulation (t_end 10 us)" "$B7" --set simulation.t_end=10us
check branch-after-release "chain.branches[0].delay: 600 us after RELEASE (at 2 ms at the earliest) is not within the simulation (t_end 2.5 ms)" "$B7" --set 'chain.branches[0].delay=0.6ms'
check branch-file-late "chain.branches[0].delay: 3 ms is not within the simulation" "$B7" --set 'chain.branches=[{"resistance":"1Ohm","delay":"3ms"}]'
check branch-index "chain.branches[1].delay: the chain has 1 discharge branch(es) (indices 0..0)" "$B7" --set 'chain.branches[1].delay=10us'
check branch-none "default.json: chain.branches[0].delay: the chain has no discharge branches" "$src/configs/default.json" --set 'chain.branches[0].delay=10us'
check sink-negative "chain.amplifier.i_sink_max: expected >= 0 A, got -1 A" "$B7" --set chain.amplifier.i_sink_max=-1A
check source-negative "chain.amplifier.i_source_max: expected >= 0 A, got -5 A" "$B7" --set chain.amplifier.i_source_max=-5A
check sink-unit "chain.amplifier.i_sink_max: expected a current in A" "$B7" --set chain.amplifier.i_sink_max=25V
check chop-fraction-zero "chain.amplifier.chop_fraction: expected > 0, got 0" "$B7" --set chain.amplifier.chop_fraction=0
check chop-fraction-above-1 "chain.amplifier.chop_fraction: expected <= 1, got 1.5" "$B7" --set chain.amplifier.chop_fraction=1.5
check chop-onset-zero "chain.amplifier.chop_onset: expected > 0, got 0" "$B7" --set chain.amplifier.chop_onset=0
check chop-slew-negative "chain.amplifier.chop_slew: expected >= 0 A/s" "$B7" --set chain.amplifier.chop_slew=-1A/us
check envelope-order "chain.amplifier.envelope[1].v: points must be in ascending voltage" "$B7" \
  --set 'chain.amplifier.envelope=[{"v":"150V","i_source":"40A","i_sink":"25A"},{"v":"0V","i_source":"40A","i_sink":"25A"}]'
check envelope-zero-sink "chain.amplifier.envelope[0].i_sink: expected > 0 A, got 0 A" "$B7" \
  --set 'chain.amplifier.envelope=[{"v":"0V","i_source":"40A","i_sink":"25A"}]' --set 'chain.amplifier.envelope[0].i_sink=0A'
# piezo-sweep refuses a plan that leaves the chapter-7 bounds before any work (fourth argument).
check_sweep() {  # name, expected substring, args...
  local name=$1 want=$2; shift 2
  "$sweep" grid "$@" --out "$tmp/sweep-$name" >"$tmp/stdout" 2>"$tmp/stderr"; rc=$?
  if [ $rc -ne 1 ] || [ "$(wc -l <"$tmp/stderr")" -ne 1 ] || ! grep -qF -- "$want" "$tmp/stderr" || [ -e "$tmp/sweep-$name" ]; then
    echo "FAIL sweep $name: rc=$rc stderr=$(head -c 400 "$tmp/stderr")"; fail=1
  else echo "ok   sweep $name: $(cat "$tmp/stderr")"; fi
}
if [ -n "$sweep" ]; then
  check_sweep branch-delay-late "ch7-branch-on.json: the grid of chain.branches[0].delay reaches 5 ms: chain.branches[0].delay: 5 ms is not within the simulation (t_end 2.5 ms)" \
    "$B7" --param 'chain.branches[0].delay=5us:5ms:8' --cosim
  check_sweep branch-zero-r "the grid of chain.branches[0].resistance reaches 0 Ohm: chain.branches[0].resistance: expected > 0 Ohm" \
    "$B7" --param 'chain.branches[0].resistance=0Ohm:2Ohm:3'
  check_sweep short-run "the grid of simulation.t_end reaches 10 us: chain.branches[0].delay: 15 us is not within the simulation" \
    "$B7" --param 'simulation.t_end=10us:2.5ms:2'
  check_sweep chop-fraction "the grid of chain.amplifier.chop_fraction reaches 1.5: chain.amplifier.chop_fraction: expected <= 1" \
    "$B7" --param 'chain.amplifier.chop_fraction=0.5:1.5:3'
fi
check computation-delay "controller.computation_delay: expected 0 <= delay <= one sample" "$src/configs/default.json" --set controller.computation_delay=30us
check drive-file "cannot open file" "$src/configs/default.json" --set 'reference={"type":"drive","file":"no-such-drive.csv"}'
check at-without-drive "reference.at: applies to a drive reference only" "$src/configs/default.json" --set reference.at=terminals
check drive-at "reference.at" "$src/configs/default.json" --set 'reference={"type":"drive","file":"x.csv","at":"probe"}'
# Multi-stack actuator (ch. 7.4, issue 12 item 8): impossible settings, one line, exit 1.
st=$src/configs/dissertation/ch7-stacks-sequential.json
check stacks-count "stacks.count: expected <= 64" "$st" --set stacks.count=65
check stacks-zero "stacks.count: expected >= 1" "$st" --set stacks.count=0
check stacks-states "64 stacks x 400 elements need 51264 states; the model holds at most 40000" "$st" --set stacks.count=64 --set stacks.elements=400
check stacks-dense "stacks.linear_solver: dense needs 6408 x 6408 doubles; at most 1000 states" "$st" --set stacks.count=8 --set stacks.elements=400 --set stacks.linear_solver=dense
check stacks-negative-r "stacks.r_switch: expected > 0 Ohm" "$st" --set stacks.r_switch=-0.1Ohm
check stacks-late "stacks.trigger: stack 5 closes at 1.29 ms, outside the simulation [0, 1 ms)" "$st" --set stacks.trigger.delay=320us
check stacks-times "stacks.trigger.times: expected one time per stack (5), got 2" "$st" --set 'stacks.trigger.times=["0us","10us"]'
check stacks-with-controller "controller: not used with 'stacks'" "$st" --set 'controller={"type":"open_loop"}'
check_analyze stacks-analyze "has no lumped actuator or control loop for piezo-sim analyze" "$st"
# An unstable loop stops early with status diverged and exit code 2.
"$bin" run "$src/configs/default.json" --out "$tmp/div" --json --set 'controller.tf="5 (z-0.7)/(z-1)"' \
  --set chain.dac.bits=0 --set chain.adc.bits=0 --set chain.amplifier.v_out_min=-1e4 \
  --set chain.amplifier.v_out_max=1e4 --set chain.amplifier.i_source_max=0 --set chain.amplifier.i_sink_max=0 \
  >"$tmp/div.json" 2>"$tmp/div.err"; rc=$?; div_rc=$rc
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

# --- a measured plant (frd): what needs a model is refused in one line
F=$src/configs/linear/frd-resonant.json
check frd-run "plant: a measured frequency response (type frd) has no model for piezo-sim run" "$F"
check_analyze frd-pz "--pz: a measured frequency response (plant type frd) has no poles" "$F" --pz "$tmp/frd-pz.csv"
check_analyze frd-step "--step: a measured frequency response (plant type frd)" "$F" --step "$tmp/frd-step.csv"
printf 'f_hz,db,deg\n10,0,0\n5,0,0\n' >"$tmp/frd-order.csv"
echo "{\"plant\": {\"type\": \"frd\", \"file\": \"$tmp/frd-order.csv\"}, \"controller\": {\"type\": \"feedback\", \"tf\": \"1\"}}" >"$tmp/frd-order.json"
check_analyze frd-order "plant.file: $tmp/frd-order.csv: row 3: frequency must increase" "$tmp/frd-order.json"
if [ -n "$tune" ]; then
  "$tune" --config "$F" --out "$tmp/frd-tune" >/dev/null 2>"$tmp/e"; rc=$?
  if [ $rc -ne 1 ] || [ "$(wc -l <"$tmp/e")" -ne 1 ] || ! grep -qF "has no model for piezo-tune" "$tmp/e" || [ -e "$tmp/frd-tune" ]; then
    echo "FAIL tune frd: rc=$rc $(cat "$tmp/e")"; fail=1
  else
    echo "ok   tune frd: $(cat "$tmp/e")"
  fi
fi
if [ -n "$sweep" ]; then
  "$sweep" sensitivity "$F" --params controller.gain --out "$tmp/frd-sweep" >/dev/null 2>"$tmp/e"; rc=$?
  if [ $rc -ne 1 ] || [ "$(wc -l <"$tmp/e")" -ne 1 ] || ! grep -qF "has no model for piezo-sweep sensitivity" "$tmp/e" || [ -e "$tmp/frd-sweep" ]; then
    echo "FAIL sweep frd: rc=$rc $(cat "$tmp/e")"; fail=1
  else
    echo "ok   sweep frd: $(cat "$tmp/e")"
  fi
fi

# --- hardening: every input class of the issue, exit 1 and one line naming file and key
C=$src/configs/default.json
check tf-exponent "default.json: controller.tf: transfer function '(z^1e300)/(z^2-1)': at character 5: the exponent must be a whole number" "$C" --set 'controller.tf="(z^1e300)/(z^2-1)"'
check tf-int-exponent "default.json: controller.tf" "$C" --set 'controller.tf="(z^2147483648)/(z^2-1)"'
many=""; for i in $(seq 500); do many="$many(z-0.5)/(z-0.4)"; done
check tf-500-factors "controller.tf: expected at most 1024 characters, got 7500" "$C" --set "controller.tf=\"$many\""
check long-unit "default.json: actuator.m: expected a mass in kg" "$C" --set "actuator.m=1$(head -c 100000 /dev/zero | tr '\0' m)"
check unit-backtracking "actuator.m: expected a mass in kg" "$C" --set "actuator.m=1$(head -c 40 /dev/zero | tr '\0' m)q"
check unit-power-max "unknown unit 'kg^2147483647'" "$C" --set actuator.m=1kg^2147483647
check unit-power-long "unknown unit 'kg^99999999999'" "$C" --set actuator.m=1kg^99999999999
check unit-power-min "unknown unit 'kg^-2147483648'" "$C" --set actuator.m=1kg^-2147483648
check unit-hex "unknown unit 'x10'" "$C" --set actuator.m=0x10
check trace-size "simulation.output_dt: 1 ns over 40 ms is 4e+07 rows x 17 columns x 8 bytes = 5.07 GiB of trace (limit 256 MiB)" "$C" --set simulation.output_dt=1ns
check ten-minutes "1 us over 600 s is 6e+08 rows x 17 columns x 8 bytes = 76 GiB of trace" "$C" --set simulation.t_end=600s
check pwl-dev-zero "default.json: reference.file: /dev/zero: not a regular file" "$C" --set reference.type=pwl --set reference.file=/dev/zero
for seed in 1e30 2e30 18446744073709551616; do
  check "seed-$seed" "chain.sensor.seed: expected an integer in [0, 9223372036854775807]" "$C" --set chain.sensor.seed=$seed
done
check max-steps "simulation.max_steps: expected an integer in [10, 10000000], got 1e+300" "$C" --set simulation.max_steps=1e300
check sample-rate "controller.sample_rate: expected <= 1 MHz, got 100 MHz" "$C" --set controller.sample_rate=1e8
check set-overflow "actuator.load: override value: number out of range" "$C" --set actuator.load=1e999
{ echo '{"actuator": {'; echo "  \"load\": 1$(head -c 999 /dev/zero | tr '\0' 0)"; echo '}}'; } >"$tmp/big.json"
check json-overflow "big.json: invalid JSON: number out of range (overflows a double) at line 2, column 11 (key actuator.load)" "$tmp/big.json"
check rlocus-range "analysis.root_locus.gain_max: expected <= 1e+09, got 1e+300" "$C" --set analysis.root_locus.gain_min=1e-300 --set analysis.root_locus.gain_max=1e300
{ cat "$C"; printf '\0{{{garbage'; } >"$tmp/nul.json"
check json-nul "nul.json: invalid JSON: NUL byte at line" "$tmp/nul.json"
printf '{"actuator": {"m": 1, "m": 2}}' >"$tmp/dup.json"
check json-duplicate "dup.json: invalid JSON: key actuator.m appears twice" "$tmp/dup.json"
check json-nul-file-name "file name contains a NUL character" "$C" --set reference.type=pwl --set 'reference.file="x.csv\u0000.json"'
check set-empty-key "actuator.m.: override path has an empty key" "$C" --set actuator.m.=1
printf 't,x\n0,0\n1e-3,zz\n' >"$tmp/bad.csv"
check pwl-row "default.json: reference.file: $tmp/bad.csv: row 3: expected two finite numbers" "$C" --set reference.type=pwl --set "reference.file=$tmp/bad.csv"
printf '0,0\n1e-3,1\n' >"$tmp/force.csv"
# (The exact path now integrates piecewise-linear forces exactly: no longer a refusal.)
check_analyze bode-points "analysis.bode_points: expected <= 100000, got 1000000" "$d/table4.3-notch.json" --set analysis.bode_points=1000000
check_analyze points-flag "--points: expected <= 100000, got 1000000" "$d/table4.3-notch.json" --points 1000000
# A proper function whose printed factors do not pair up is accepted (grouped into one section).
"$bin" analyze "$d/table4.3-notch.json" --json --set 'controller.tf="0.01 (z-0.5)*(z-0.6)/(z^2-1.5z+0.5)"' >/dev/null 2>"$tmp/e"; rc=$?
if [ $rc -eq 1 ]; then echo "FAIL proper-regrouped: $(cat "$tmp/e")"; fail=1; else echo "ok   proper-regrouped: exit $rc"; fi

# A CVODE failure stops the run (exit 2) with the flag's name; under the sanitizer job a leak of
# that name (CVodeGetReturnFlagName's malloc'd string) would fail the run at exit. (Tight
# tolerances and a 2 A sink limit: on the linear loop CVODE integrates a zero remainder and
# needs about one step per sample; at the limit it integrates the limited part.)
"$bin" run "$C" --out "$tmp/cvode" --set simulation.max_steps=10 --set simulation.rtol=1e-10 --set simulation.atol=1e-12 \
  --set chain.amplifier.i_sink_max=2A >/dev/null 2>"$tmp/e"; rc=$?
if [ $rc -ne 2 ] || ! grep -qF "CVODE failed at t = 0.0200402579 s (CV_TOO_MUCH_WORK)" "$tmp/e"; then
  echo "FAIL cvode-failure: rc=$rc $(cat "$tmp/e")"; fail=1
else echo "ok   cvode-failure: $(cat "$tmp/e")"; fi

# --- outputs: non-regular paths refused, symlinks and stdout written through, nothing half-done
a=$d/table4.3-notch.json
out_check() {  # name, expected substring, args...
  local name=$1 want=$2; shift 2
  "$bin" analyze "$a" "$@" >"$tmp/stdout" 2>"$tmp/stderr"; rc=$?
  if [ $rc -ne 1 ] || [ "$(wc -l <"$tmp/stderr")" -ne 1 ] || ! grep -qF -- "$want" "$tmp/stderr"; then
    echo "FAIL out $name: rc=$rc $(cat "$tmp/stderr")"; fail=1
  else echo "ok   out $name: $(cat "$tmp/stderr")"; fi
}
mkfifo "$tmp/fifo"
out_check fifo "$tmp/fifo: not a regular file (refusing to replace it)" --bode "$tmp/fifo"
[ -p "$tmp/fifo" ] || { echo "FAIL out fifo replaced"; fail=1; }
if [ "$(id -u)" -eq 0 ] && mknod "$tmp/full" c 1 7 2>/dev/null; then  # a /dev/full node
  out_check device "$tmp/full: not a regular file" --bode "$tmp/full"
  [ -c "$tmp/full" ] || { echo "FAIL out device replaced"; fail=1; }
fi
out_check folder "is a folder, expected a file name" --bode "$tmp"
out_check proc "/proc/x.csv: cannot create a file in /proc" --out "$tmp/proc-out" --rlocus /proc/x.csv
[ -e "$tmp/proc-out" ] && { echo "FAIL out proc: $tmp/proc-out left behind: $(ls -A "$tmp/proc-out")"; fail=1; }
echo old >"$tmp/target.csv"; ln -s target.csv "$tmp/link.csv"
"$bin" analyze "$a" --bode "$tmp/link.csv" >/dev/null 2>&1
if [ -L "$tmp/link.csv" ] && head -1 "$tmp/target.csv" | grep -q '^f_hz,'; then echo "ok   out symlink: written to its target";
else echo "FAIL out symlink"; fail=1; fi
for s in - /dev/stdout; do
  "$bin" analyze "$a" --json --pz "$s" >"$tmp/stdout" 2>"$tmp/stderr"
  if grep -q '^kind,' "$tmp/stdout" || grep -q '^re,' "$tmp/stdout" || grep -q 'pole' "$tmp/stdout"; then echo "ok   out stdout '$s'";
  else echo "FAIL out stdout '$s': $(head -c 200 "$tmp/stdout") $(cat "$tmp/stderr")"; fail=1; fi
done
mkdir -p "$tmp/keep/metrics.json"; echo keep >"$tmp/keep/trace.csv"
"$bin" run "$C" --out "$tmp/keep" >/dev/null 2>"$tmp/stderr"; rc=$?
if [ $rc -eq 1 ] && [ "$(cat "$tmp/keep/trace.csv")" = keep ] && [ "$(ls -A "$tmp/keep" | wc -l)" -eq 2 ]; then
  echo "ok   out metrics-folder: $(cat "$tmp/stderr"), trace.csv kept"
else echo "FAIL out metrics-folder: rc=$rc $(ls -A "$tmp/keep")"; fail=1; fi
for sig in TERM INT; do  # interrupted: no temporaries, no folder it created
  "$bin" run "$C" --out "$tmp/int-$sig/sub" --set simulation.t_end=30s --set simulation.output_dt=1ms >/dev/null 2>&1 &
  pid=$!
  for _ in $(seq 100); do [ -n "$(ls -A "$tmp/int-$sig/sub" 2>/dev/null)" ] && break; sleep 0.05; done
  kill -$sig $pid; wait $pid 2>/dev/null
  if [ -e "$tmp/int-$sig" ]; then echo "FAIL out SIG$sig: left $(find "$tmp/int-$sig")"; fail=1; else echo "ok   out SIG$sig: nothing left"; fi
done
"$bin" run "$C" --out "$tmp/set" >/dev/null 2>&1
if [ -s "$tmp/set/manifest.json" ] && grep -q '"trace.csv"' "$tmp/set/manifest.json" && [ -z "$(ls -A "$tmp/set" | grep -v -e '^trace.csv$' -e '^metrics.json$' -e '^manifest.json$')" ]; then
  echo "ok   out manifest: written last, no temporaries"
else echo "FAIL out manifest: $(ls -A "$tmp/set")"; fail=1; fi

# --- --version, --help, and the README's exit-code table
"$bin" --version >"$tmp/v" 2>&1; rc=$?
if [ $rc -eq 0 ] && grep -q '^piezo-sim (piezo-fms) [0-9]' "$tmp/v" && grep -q '^SUNDIALS 6' "$tmp/v" && grep -q '^NLopt ' "$tmp/v" && grep -q '^Eigen 3' "$tmp/v"; then
  echo "ok   --version: $(head -1 "$tmp/v")"
else echo "FAIL --version: rc=$rc $(cat "$tmp/v")"; fail=1; fi
for sub in run analyze; do
  "$bin" $sub --help >"$tmp/h" 2>&1
  if grep -q "^  piezo-sim $sub configs/" "$tmp/h"; then echo "ok   $sub --help has an example"; else echo "FAIL $sub --help: no example"; fail=1; fi
done
# Each code in the README table is produced by the command this script gives for it.
declare -A demo
"$bin" analyze "$d/table4.3-notch.json" >/dev/null 2>&1; demo[0]=$?
"$bin" run "$tmp/none.json" >/dev/null 2>&1; demo[1]=$?
"$bin" run --bogus >/dev/null 2>&1; usage=$?
demo[2]=$div_rc
"$bin" analyze "$d/table4.3-integrator.json" --json >/dev/null 2>&1; demo[3]=$?
# Code 4 is piezo-tune's: a spec that cannot be met (third argument: the piezo-tune binary).
demo[4]=-1
if [ -n "$tune" ]; then "$tune" --config "$src/configs/default.json" --target rise=50us --target undershoot=10% --filter notch --no-verify >/dev/null 2>&1; demo[4]=$?; fi
codes=$(sed -n '/^## Exit codes/,/^## /p' "$src/README.md" | sed -n 's/^| *\([0-9][0-9]*\) *|.*/\1/p' | tr '\n' ' ')
if [ "$codes" != "0 1 2 3 4 " ] || [ "${demo[0]}" -ne 0 ] || [ "${demo[1]}" -ne 1 ] || [ $usage -ne 1 ] || [ "${demo[2]}" -ne 2 ] || [ "${demo[3]}" -ne 3 ] || [ "${demo[4]}" -ne 4 ]; then
  echo "FAIL exit-code table: README lists '$codes'; got ok=${demo[0]} bad=${demo[1]} usage=$usage diverged=${demo[2]} unstable=${demo[3]} infeasible=${demo[4]}"; fail=1
else echo "ok   exit-code table: README lists $codes and each is produced"; fi
rm -rf "$tmp"
exit $fail
