#!/usr/bin/env bash
# scripts/check_includes.py refuses what it is there to refuse: each mutation of a copy of src/
# must fail the check, naming the file and line of the breach; the unmutated copy must pass.
set -u
src=$1; py=${2:-python3}; tmp=$(mktemp -d); fail=0
trap 'rm -rf "$tmp"' EXIT
fresh() {  # a clean copy of src/ and the layer table
  rm -rf "$tmp/repo"; mkdir -p "$tmp/repo/docs"
  cp -r "$src/src" "$tmp/repo/src"; cp "$src/docs/architecture.md" "$tmp/repo/docs/"
}
expect() {  # name, exit code wanted, substring wanted in the output
  local name=$1 rc_want=$2 want=$3
  "$py" "$src/scripts/check_includes.py" "$tmp/repo" >"$tmp/out" 2>&1; local rc=$?
  if [ $rc -ne "$rc_want" ] || ! grep -qF -- "$want" "$tmp/out"; then
    echo "FAIL $name: rc=$rc (wanted $rc_want), output: $(head -c 600 "$tmp/out")"; fail=1
  else
    echo "ok   $name: $(grep -F -- "$want" "$tmp/out" | head -1)"
  fi
}
fresh
expect unmutated 0 "layers respected, no include cycle"

# A leaf (version/, the bottom layer) including the top of the tools (tune/): refused with file:line.
fresh
f=$tmp/repo/src/version/version.cpp
echo '#include "tune/tune.hpp"' >>"$f"
line=$(wc -l <"$f")
expect leaf-includes-top 1 "src/version/version.cpp:$line: version (layer 1"
expect leaf-names-target 1 "includes \"tune/tune.hpp\" of tune"

# An engine including the configuration above it.
fresh
f=$tmp/repo/src/sim/simulator.cpp
sed -i '1i #include "config/config.hpp"' "$f"
expect engine-includes-config 1 "src/sim/simulator.cpp:1: sim (layer"

# Two folders of one layer including each other: a cycle, refused although no layer is crossed.
fresh
echo '#include "plant/plant.hpp"' >>"$tmp/repo/src/scenario/scenario.cpp"
expect same-layer-cycle 1 "include cycle between folders: plant, scenario"

# A new folder that the layer table does not list.
fresh
mkdir -p "$tmp/repo/src/newmod"; echo '#include "units/quantity.hpp"' >"$tmp/repo/src/newmod/a.cpp"
expect unlisted-folder 1 "src/newmod: the folder is in no layer"

exit $fail
