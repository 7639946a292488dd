include(GoogleTest)
# The unit tests form one program, piezo_tests, except two that need a process of their own:
# evaluator_test replaces the global operator new to count allocations, and identify_shared_test
# (fits of the shared captures, seconds each) is labelled slow. Each file of piezo_tests wraps its
# cases in a namespace named after it, so that the fast build can join several files into one
# translation unit (gtest's and Eigen's templates are then compiled once per batch, not per file).
set(PIEZO_TESTS
  units_test controller_test metrics_test config_test parameters_test
  sim_test plant_test driven_test lti_test analysis_test sweep_test scope_test fit_test identify_test
  batch_test io_test app_library_test hardening_test hardening2_test tune_test tune_verdict_test stacks_test codegen_test disk_margin_test margin_suite_test linear_plant_sim_test
  solvers_test hysteresis_test asymmetry_test)
list(TRANSFORM PIEZO_TESTS APPEND .cpp OUTPUT_VARIABLE _test_sources)
add_executable(piezo_tests ${_test_sources})
add_executable(evaluator_test evaluator_test.cpp)
set(_test_programs piezo_tests evaluator_test)
if(PIEZO_BUILD_SLOW_TESTS)
  add_executable(identify_shared_test identify_shared_test.cpp)
  list(APPEND _test_programs identify_shared_test)
endif()
foreach(t ${_test_programs})
  target_link_libraries(${t} PRIVATE piezo GTest::gtest_main)
  target_compile_definitions(${t} PRIVATE PIEZO_SOURCE_DIR="${PROJECT_SOURCE_DIR}")
  if(PIEZO_FAST_BUILD)
    if(t STREQUAL "piezo_tests")
      target_precompile_headers(${t} PRIVATE <gtest/gtest.h> ${PIEZO_PCH_HEADERS})
      set_target_properties(${t} PROPERTIES UNITY_BUILD ON UNITY_BUILD_BATCH_SIZE 5)
    else()
      target_precompile_headers(${t} REUSE_FROM piezo_tests)
    endif()
  endif()
endforeach()
# The exported C code is compiled with the system C compiler and compared with Controller::step().
target_compile_definitions(piezo_tests PRIVATE PIEZO_C_COMPILER="${CMAKE_C_COMPILER}")
gtest_discover_tests(piezo_tests DISCOVERY_TIMEOUT 60)
gtest_discover_tests(evaluator_test DISCOVERY_TIMEOUT 30)
# Release job only (the sanitizer job builds without them; identify_test exercises the same code
# on a synthetic capture).
if(PIEZO_BUILD_SLOW_TESTS)
  gtest_discover_tests(identify_shared_test DISCOVERY_TIMEOUT 30 PROPERTIES LABELS slow)
endif()

add_test(NAME cli_bad_input COMMAND bash ${CMAKE_CURRENT_SOURCE_DIR}/cli_bad_input.sh $<TARGET_FILE:piezo-sim> ${PROJECT_SOURCE_DIR} $<TARGET_FILE:piezo-tune> $<TARGET_FILE:piezo-sweep>)
add_test(NAME cli_fit COMMAND bash ${CMAKE_CURRENT_SOURCE_DIR}/cli_fit.sh $<TARGET_FILE:piezo-fit> $<TARGET_FILE:piezo-sim> ${PROJECT_SOURCE_DIR} $<TARGET_FILE:piezo-tune>)
add_test(NAME tune_cli COMMAND bash ${CMAKE_CURRENT_SOURCE_DIR}/tune_cli.sh $<TARGET_FILE:piezo-tune> $<TARGET_FILE:piezo-sim> ${PROJECT_SOURCE_DIR} ${CMAKE_C_COMPILER} $<TARGET_FILE:piezo-sweep>)
add_test(NAME code_in_loop_cli COMMAND bash ${CMAKE_CURRENT_SOURCE_DIR}/code_in_loop_cli.sh $<TARGET_FILE:piezo-tune> $<TARGET_FILE:piezo-sim> ${PROJECT_SOURCE_DIR})
add_test(NAME cli_hardening23 COMMAND bash ${CMAKE_CURRENT_SOURCE_DIR}/cli_hardening23.sh $<TARGET_FILE:piezo-sim> $<TARGET_FILE:piezo-sweep> $<TARGET_FILE:piezo-fit> ${PROJECT_SOURCE_DIR} $<TARGET_FILE:piezo-tune>)
add_test(NAME sweep_parallel COMMAND bash ${CMAKE_CURRENT_SOURCE_DIR}/sweep_parallel.sh $<TARGET_FILE:piezo-sweep> ${PROJECT_SOURCE_DIR})
# The library's folders form the layers of docs/architecture.md: no folder includes a higher layer, no cycle.
find_package(Python3 COMPONENTS Interpreter REQUIRED)
add_test(NAME include_layers COMMAND ${Python3_EXECUTABLE} ${PROJECT_SOURCE_DIR}/scripts/check_includes.py ${PROJECT_SOURCE_DIR})
# ... and it refuses a leaf folder that includes a top one, a cycle within a layer, an unlisted folder.
add_test(NAME include_layers_mutation COMMAND bash ${CMAKE_CURRENT_SOURCE_DIR}/include_layers_mutation.sh ${PROJECT_SOURCE_DIR} ${Python3_EXECUTABLE})
# Library messages name values; only the tools name their flags (apps/common/tool.hpp).
add_test(NAME library_messages_name_values COMMAND ${Python3_EXECUTABLE} ${PROJECT_SOURCE_DIR}/scripts/check_flag_messages.py ${PROJECT_SOURCE_DIR})
# No function in src/ longer than 150 lines, none in apps/ longer than 80 (named exceptions listed in the script).
add_test(NAME function_length COMMAND ${Python3_EXECUTABLE} ${PROJECT_SOURCE_DIR}/scripts/check_function_length.py ${PROJECT_SOURCE_DIR})
add_test(NAME function_length_self_test COMMAND ${Python3_EXECUTABLE} ${PROJECT_SOURCE_DIR}/scripts/check_function_length.py --self-test)
# The hysteresis test data are what the independent generator writes (pure Python, no numpy).
add_test(NAME hysteresis_data COMMAND ${Python3_EXECUTABLE} ${PROJECT_SOURCE_DIR}/scripts/make_hysteresis_data.py --check ${PROJECT_SOURCE_DIR}/data/hysteresis)
# Install into a scratch prefix and build a consumer with find_package(piezo).
set(_consumer_flags "")
if(PIEZO_SANITIZE)
  set(_consumer_flags "-fsanitize=${PIEZO_SANITIZE}")
endif()
add_test(NAME install_consumer COMMAND bash ${CMAKE_CURRENT_SOURCE_DIR}/install_test.sh ${PROJECT_BINARY_DIR} ${PROJECT_SOURCE_DIR} "${_consumer_flags}" ${CMAKE_CXX_COMPILER})
# The CLI scripts take 10 to 70 s each: started first, so that the short tests fill the other core
# (a clean build has no timing data for ctest to order by).
set_tests_properties(cli_fit tune_cli code_in_loop_cli cli_bad_input cli_hardening23 PROPERTIES COST 1000)
