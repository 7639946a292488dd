#!/usr/bin/env bash
# Configures and builds piezo-fms (Release, precompiled headers, unity build; Ninja when installed)
# into ./build.
# Usage: scripts/build.sh [extra cmake args]   (-DPIEZO_FAST_BUILD=OFF for the plain build)
set -euo pipefail
cd "$(dirname "$0")/.."
source scripts/generator.sh
# shellcheck disable=SC2046
cmake -S . -B build $(cmake_generator build "$@") -DCMAKE_BUILD_TYPE=Release -DPIEZO_FAST_BUILD=ON "$@" >/dev/null
cmake --build build -j "$(nproc)"
