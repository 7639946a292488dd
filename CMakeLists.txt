cmake_minimum_required(VERSION 3.22)
project(piezo-fms VERSION 0.1.0 LANGUAGES C CXX)

set(CMAKE_CXX_STANDARD 20)
set(CMAKE_CXX_STANDARD_REQUIRED ON)
set(CMAKE_CXX_EXTENSIONS OFF)
if(NOT CMAKE_BUILD_TYPE)
  set(CMAKE_BUILD_TYPE Release)
endif()
add_compile_options(-Wall -Wextra -Wpedantic)

option(PIEZO_BUILD_TESTS "Build the unit tests" ON)
option(PIEZO_BUILD_SLOW_TESTS "Build the tests labelled slow (the fits of the shared captures)" ON)
option(PIEZO_BUILD_BENCH "Build the benchmarks" ON)
option(PIEZO_BUILD_APPS "Build the command-line tools" ON)
option(PIEZO_BUILD_FUZZ "Build the libFuzzer targets in tests/fuzz (clang only)" OFF)
option(PIEZO_FAST_BUILD "Precompiled headers and a unity build of the library: fewer, larger translation units (scripts/build.sh and CI)" OFF)
set(PIEZO_SANITIZE "" CACHE STRING "Sanitizers for every target, e.g. address,undefined (errors are fatal)")

if(PIEZO_SANITIZE)
  add_compile_options(-fsanitize=${PIEZO_SANITIZE} -fno-sanitize-recover=all -fno-omit-frame-pointer)
  add_link_options(-fsanitize=${PIEZO_SANITIZE} -fno-sanitize-recover=all)
endif()
if(PIEZO_BUILD_FUZZ)
  if(NOT CMAKE_CXX_COMPILER_ID MATCHES "Clang")
    message(FATAL_ERROR "PIEZO_BUILD_FUZZ needs clang (scripts/fuzz.sh uses clang++-14)")
  endif()
  # The library and the fuzz targets get coverage instrumentation (src/CMakeLists.txt,
  # tests/fuzz/CMakeLists.txt); the fuzz executables link the libFuzzer driver. The tests and the
  # tools do not need it (it costs a tenth of their compile time).
  set(PIEZO_FUZZ_COVERAGE -fsanitize=fuzzer-no-link)
endif()

# All dependencies come from Debian packages (scripts/setup.sh installs them).
find_package(SUNDIALS 6.4 REQUIRED)
find_package(Eigen3 3.4 REQUIRED NO_MODULE)
find_package(NLopt REQUIRED)
find_package(CLI11 REQUIRED)
find_package(nlohmann_json 3.10 REQUIRED)
find_package(fmt REQUIRED)
find_package(OpenMP REQUIRED)  # GCC's libgomp: batch runs over variants

if(PIEZO_FAST_BUILD)
  # Much of a translation unit's time is Eigen, nlohmann-json, fmt, CLI11 and gtest: parse them
  # once per target (precompiled header); src/CMakeLists.txt also compiles the library in a few
  # large units (the same templates instantiated once per unit instead of once per file).
  set(PIEZO_PCH_HEADERS <Eigen/Dense> <nlohmann/json.hpp> <fmt/format.h> <algorithm> <cmath> <functional>
      <map> <memory> <optional> <string> <string_view> <vector>)
endif()

include(GNUInstallDirs)
add_subdirectory(src)
if(PIEZO_BUILD_APPS)
  add_subdirectory(apps)
endif()
if(PIEZO_BUILD_FUZZ)
  add_subdirectory(tests/fuzz)
endif()

# --- install: tools, library, headers (src/<module>/ under include/piezo/), schema and configs,
# and a CMake package: find_package(piezo) + target_link_libraries(x piezo::piezo).
include(CMakePackageConfigHelpers)
set(PIEZO_CMAKE_DIR ${CMAKE_INSTALL_LIBDIR}/cmake/piezo)
install(EXPORT piezoTargets NAMESPACE piezo:: DESTINATION ${PIEZO_CMAKE_DIR})
configure_package_config_file(cmake/piezoConfig.cmake.in ${CMAKE_CURRENT_BINARY_DIR}/piezoConfig.cmake
                              INSTALL_DESTINATION ${PIEZO_CMAKE_DIR})
write_basic_package_version_file(${CMAKE_CURRENT_BINARY_DIR}/piezoConfigVersion.cmake COMPATIBILITY SameMinorVersion)
install(FILES ${CMAKE_CURRENT_BINARY_DIR}/piezoConfig.cmake ${CMAKE_CURRENT_BINARY_DIR}/piezoConfigVersion.cmake
        DESTINATION ${PIEZO_CMAKE_DIR})
install(DIRECTORY configs/ DESTINATION ${CMAKE_INSTALL_DATADIR}/piezo-fms/configs)
install(DIRECTORY data/ DESTINATION ${CMAKE_INSTALL_DATADIR}/piezo-fms/data)
install(FILES README.md DESTINATION ${CMAKE_INSTALL_DOCDIR})

# --- cpack -G DEB: Depends from the linked shared libraries (dpkg-shlibdeps).
set(CPACK_PACKAGE_NAME piezo-fms)
set(CPACK_PACKAGE_VENDOR "piezo-fms")
set(CPACK_PACKAGE_CONTACT "piezo-fms maintainers <piezo-fms@localhost>")
set(CPACK_PACKAGE_DESCRIPTION_SUMMARY "simulate and analyse controllers of piezo-actuated fast mechanical switches")
set(CPACK_PACKAGING_INSTALL_PREFIX /usr)
set(CPACK_DEBIAN_FILE_NAME DEB-DEFAULT)
set(CPACK_DEBIAN_PACKAGE_SECTION science)
set(CPACK_DEBIAN_PACKAGE_SHLIBDEPS ON)
set(CPACK_DEBIAN_PACKAGE_RECOMMENDS "gnuplot-nox")
set(CPACK_DEBIAN_PACKAGE_SUGGESTS "libsundials-dev, libeigen3-dev, nlohmann-json3-dev, libfmt-dev")
include(CPack)

if(PIEZO_BUILD_TESTS)
  enable_testing()
  find_package(GTest REQUIRED)
  add_subdirectory(tests)
endif()
if(PIEZO_BUILD_BENCH)
  find_package(benchmark REQUIRED)
  add_subdirectory(bench)
endif()
