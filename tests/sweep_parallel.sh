#!/usr/bin/env bash
# Shards of a Monte Carlo sweep run through GNU parallel and merged must equal one unsharded run,
# byte for byte (results.csv, results.json, summary.txt, run.json).
# Usage: sweep_parallel.sh <piezo-sweep binary> <repository root>
set -euo pipefail
bin=$1
src=$2
tmp=$(mktemp -d)
trap 'rm -rf "$tmp"' EXIT
args=(montecarlo "$src/configs/default.json" --samples 300 --seed 11
      --dist 'm=normal(0.8kg,5%)' --dist 'k=uniform(80N/um,100N/um)' --dist 'T=lognormal(27N/V,3%)')
"$bin" "${args[@]}" --out "$tmp/whole" --threads 2 >/dev/null 2>&1
parallel --halt now,fail=1 -j 2 "$bin" "${args[@]@Q}" --shard {}/4 --threads 1 --out "$tmp/shard{}" '>/dev/null 2>&1' ::: 1 2 3 4
"$bin" merge "$tmp"/shard{3,1,4,2} --out "$tmp/merged" >/dev/null
for f in results.csv results.json summary.txt run.json; do
  cmp "$tmp/whole/$f" "$tmp/merged/$f"
done
rows=$(($(wc -l < "$tmp/merged/results.csv") - 1))
[ "$rows" -eq 300 ] || { echo "expected 300 rows, got $rows"; exit 1; }
echo "4 shards through GNU parallel merged = unsharded run ($rows rows, identical bytes)"

# The stack-delay search (ch. 7.4) gives the same bytes on 1 and 2 threads.
st=(stack-delay "$src/configs/dissertation/ch7-stacks-sequential.json" --set stacks.elements=4 --range 0us:40us --steps 11)
"$bin" "${st[@]}" --threads 1 --out "$tmp/d1" >/dev/null
"$bin" "${st[@]}" --threads 2 --out "$tmp/d2" >/dev/null
cmp "$tmp/d1/delays.csv" "$tmp/d2/delays.csv"
cmp "$tmp/d1/delay.json" "$tmp/d2/delay.json"
[ "$(($(wc -l < "$tmp/d1/delays.csv") - 1))" -eq 11 ] || { echo "expected 11 delays"; exit 1; }
echo "stack-delay on 1 and 2 threads: identical bytes"
