# Sourced by scripts/build.sh and scripts/test.sh: cmake_generator DIR prints "-G Ninja" when ninja
# is installed and DIR is new or already a Ninja build (an existing Makefile build keeps its
# generator: CMake cannot switch one in place).
cmake_generator() {
  local cache=$1/CMakeCache.txt
  command -v ninja >/dev/null 2>&1 || return 0
  if [ ! -f "$cache" ] || grep -q '^CMAKE_GENERATOR:INTERNAL=Ninja$' "$cache"; then echo "-G Ninja"; fi
}
