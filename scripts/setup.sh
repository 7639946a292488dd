#!/usr/bin/env bash
# Installs the Debian packages piezo-fms needs to build and test, skipping what is present.
# Runs as root, or through sudo when the user is not root. Safe to run repeatedly.
# Usage: scripts/setup.sh [--fuzz]   (--fuzz adds clang-14 and its runtimes for scripts/fuzz.sh)
set -euo pipefail

packages=(
  build-essential cmake pkg-config git ca-certificates   # toolchain
  ninja-build                                            # build tool (scripts/build.sh, scripts/test.sh)
  libsundials-dev                                        # CVODE: integrates the actuator model
  libsuitesparse-dev                                     # KLU: CVODE's sparse direct solver (multi-stack model)
  libeigen3-dev                                          # fixed-size linear algebra, matrix exponential
  libnlopt-cxx-dev                                       # optimisation (fit, tune)
  libcli11-dev                                           # command-line parsing
  nlohmann-json3-dev                                     # configs, results
  libfmt-dev                                             # formatting
  googletest libgtest-dev libgmock-dev                   # unit tests
  libbenchmark-dev                                       # benchmarks
  gnuplot-nox                                            # --plot
  parallel                                               # sharded sweeps on several machines (test)
  python3                                                # tests: include-layer check, JSON checks in the CLI tests
)
# Only for the clang build (scripts/test.sh's sanitizer job, scripts/fuzz.sh). Packages are
# installed without their Recommends, so everything the clang build links is named here:
#   clang-14            the compiler (libFuzzer instrumentation needs clang)
#   libclang-rt-14-dev  clang's runtimes: libFuzzer's driver for -fsanitize=fuzzer, ASan, UBSan and
#                       FuzzedDataProvider.h (only a Recommends of clang's own packages);
#                       libfuzzer-14-dev's separate libFuzzer.a is not used
#   libomp-14-dev       LLVM's OpenMP runtime: the project and SUNDIALS' CMake package both ask
#                       for OpenMP, which with clang is libomp, not gcc's libgomp
fuzz_packages=(clang-14 libclang-rt-14-dev libomp-14-dev)
if [ "${1:-}" = "--fuzz" ]; then packages+=("${fuzz_packages[@]}"); fi

missing=()
for p in "${packages[@]}"; do
  if ! dpkg-query -W -f='${Status}' "$p" 2>/dev/null | grep -q "install ok installed"; then
    missing+=("$p")
  fi
done

if [ ${#missing[@]} -eq 0 ]; then
  echo "setup: all ${#packages[@]} packages present"
  exit 0
fi

if [ "$(id -u)" -eq 0 ]; then
  as_root=()
elif command -v sudo >/dev/null 2>&1; then
  as_root=(sudo)
else
  echo "setup: missing packages (${missing[*]}) and not root; install them or run as root" >&2
  exit 1
fi

echo "setup: installing ${missing[*]}"
export DEBIAN_FRONTEND=noninteractive
"${as_root[@]}" apt-get update -qq
"${as_root[@]}" apt-get install -y -qq --no-install-recommends "${missing[@]}" >/dev/null
echo "setup: done"
