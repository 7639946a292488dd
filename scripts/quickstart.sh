#!/usr/bin/env bash
# Set-up, build, and run the default scenario (415 g PPA40L, PI + notch, t_tail 150 us).
set -euo pipefail
cd "$(dirname "$0")/.."
scripts/setup.sh
scripts/build.sh
build/bin/piezo-sim run configs/default.json --out out/default
