#!/usr/bin/env bash
# cmake --install into a scratch prefix, then build a tiny consumer project with
# find_package(piezo) + piezo::piezo and check what it computes, and the installed layout.
# Usage: install_test.sh <build dir> <source dir> [extra CXX flags, e.g. sanitizers] [C++ compiler]
set -u
build=$1; src=$2; flags=${3:-}; cxx=${4:-c++}; tmp=$(mktemp -d); fail=0
trap 'rm -rf "$tmp"' EXIT
cmake --install "$build" --prefix "$tmp/prefix" >/dev/null || { echo "FAIL cmake --install"; exit 1; }
for f in bin/piezo-sim include/piezo/units/quantity.hpp include/piezo/io/config_loader.hpp \
         share/piezo-fms/configs/schema.json share/piezo-fms/configs/default.json lib/cmake/piezo/piezoConfig.cmake; do
  [ -e "$tmp/prefix/$f" ] || { echo "FAIL not installed: $f"; fail=1; }
done
ls "$tmp"/prefix/lib*/libpiezo.a >/dev/null 2>&1 || { echo "FAIL libpiezo.a not installed"; fail=1; }
cmake -S "$src/tests/install_consumer" -B "$tmp/consumer" -DCMAKE_PREFIX_PATH="$tmp/prefix" -DCMAKE_CXX_COMPILER="$cxx" \
  -DCMAKE_CXX_FLAGS="$flags" -DCMAKE_EXE_LINKER_FLAGS="$flags" >"$tmp/log" 2>&1 &&
  cmake --build "$tmp/consumer" >>"$tmp/log" 2>&1 || { echo "FAIL consumer build:"; tail -20 "$tmp/log"; exit 1; }
out=$("$tmp/consumer/consumer")
# 0.5 (2-1)/(2-0.5) = 1/3
if [ "$out" = "0.415 0.333333 $(sed -n 's/^project(piezo-fms VERSION \([0-9.]*\).*/\1/p' "$src/CMakeLists.txt")" ]; then
  echo "ok   consumer: $out"
else echo "FAIL consumer printed '$out'"; fail=1; fi
"$tmp/prefix/bin/piezo-sim" run "$tmp/prefix/share/piezo-fms/configs/default.json" --out "$tmp/run" >/dev/null ||
  { echo "FAIL installed piezo-sim run on the shipped default config"; fail=1; }
exit $fail
