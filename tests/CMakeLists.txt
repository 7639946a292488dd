include(GoogleTest)
set(PIEZO_TESTS units_test controller_test metrics_test config_test sim_test lti_test analysis_test hardening_test)
foreach(t ${PIEZO_TESTS})
  add_executable(${t} ${t}.cpp)
  target_link_libraries(${t} PRIVATE piezo GTest::gtest_main)
  target_compile_definitions(${t} PRIVATE PIEZO_SOURCE_DIR="${PROJECT_SOURCE_DIR}")
  gtest_discover_tests(${t} DISCOVERY_TIMEOUT 30)
endforeach()
# The exported C code is compiled with the system C compiler and compared with Controller::step().
target_compile_definitions(controller_test PRIVATE PIEZO_C_COMPILER="${CMAKE_C_COMPILER}")

add_test(NAME cli_bad_input COMMAND bash ${CMAKE_CURRENT_SOURCE_DIR}/cli_bad_input.sh $<TARGET_FILE:piezo-sim> ${PROJECT_SOURCE_DIR})
# Install into a scratch prefix and build a consumer with find_package(piezo).
set(_consumer_flags "")
if(PIEZO_SANITIZE)
  set(_consumer_flags "-fsanitize=${PIEZO_SANITIZE}")
endif()
add_test(NAME install_consumer COMMAND bash ${CMAKE_CURRENT_SOURCE_DIR}/install_test.sh ${PROJECT_BINARY_DIR} ${PROJECT_SOURCE_DIR} "${_consumer_flags}")
