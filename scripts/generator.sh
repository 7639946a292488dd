# Sourced by scripts/build.sh and scripts/test.sh: cmake_generator DIR [CMAKE ARGS] prints
# "-G Ninja" when ninja is installed, the arguments choose no generator themselves and DIR is new
# or already a Ninja build (an existing Makefile build keeps its generator: CMake cannot switch
# one in place).
cmake_generator() {
  local cache=$1/CMakeCache.txt a
  shift
  for a in "$@"; do case $a in -G*) return 0 ;; esac; done
  command -v ninja >/dev/null 2>&1 || return 0
  if [ ! -f "$cache" ] || grep -q '^CMAKE_GENERATOR:INTERNAL=Ninja$' "$cache"; then echo "-G Ninja"; fi
}
