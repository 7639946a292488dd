# The piezo library: one folder per domain module, public headers beside their sources.
set(SCHEMA_JSON ${PROJECT_SOURCE_DIR}/configs/schema.json)
set(SCHEMA_CPP ${CMAKE_CURRENT_BINARY_DIR}/scenario_schema.cpp)
add_custom_command(
  OUTPUT ${SCHEMA_CPP}
  COMMAND ${CMAKE_COMMAND} -DIN=${SCHEMA_JSON} -DOUT=${SCHEMA_CPP} -P ${PROJECT_SOURCE_DIR}/cmake/embed_schema.cmake
  DEPENDS ${SCHEMA_JSON} ${PROJECT_SOURCE_DIR}/cmake/embed_schema.cmake
  COMMENT "Embedding configs/schema.json")

# Git revision at configure time, for --version.
set(PIEZO_GIT_REVISION unknown)
find_package(Git QUIET)
if(GIT_FOUND)
  execute_process(COMMAND ${GIT_EXECUTABLE} describe --always --dirty --abbrev=10
                  WORKING_DIRECTORY ${PROJECT_SOURCE_DIR} OUTPUT_VARIABLE _rev OUTPUT_STRIP_TRAILING_WHITESPACE
                  RESULT_VARIABLE _rc ERROR_QUIET)
  if(_rc EQUAL 0 AND _rev)
    set(PIEZO_GIT_REVISION ${_rev})
  endif()
endif()
configure_file(version/build_info.hpp.in ${CMAKE_CURRENT_BINARY_DIR}/generated/piezo_build_info.hpp @ONLY)

add_library(piezo
  version/version.cpp
  units/quantity.cpp
  model/actuator.cpp
  model/stack_actuator.cpp
  chain/signal_chain.cpp
  control/design.cpp
  control/controller.cpp
  control/tf_expression.cpp
  reference/trajectory.cpp
  reference/drive.cpp
  disturbance/disturbance.cpp
  metrics/move_metrics.cpp
  lti/polynomial.cpp
  lti/system.cpp
  lti/discretize.cpp
  lti/margins.cpp
  lti/disk_margin.cpp
  lti/expression.cpp
  plant/plant.cpp
  plant/state_space.cpp
  analysis/loop_evaluator.cpp
  analysis/loop_analysis.cpp
  analysis/frd_analysis.cpp
  solvers/cvode.cpp
  solvers/nlopt_driver.cpp
  sim/plant.cpp
  sim/trace.cpp
  sim/cvode_integrator.cpp
  sim/exact_zoh.cpp
  sim/hold_cache.cpp
  sim/fixed_step.cpp
  sim/options.cpp
  sim/driven.cpp
  sim/simulator.cpp
  sim/row_projector.cpp
  sim/linear_plant_simulation.cpp
  sim/compiled_controller.cpp
  codegen/isr_code.cpp
  codegen/compare.cpp
  scenario/scenario.cpp
  config/schema.cpp
  config/config.cpp
  config/parameters.cpp
  config/range.cpp
  config/stack_options.cpp
  io/config_loader.cpp
  io/config_writer.cpp
  io/sweep_output.cpp
  io/tune_output.cpp
  io/fit_output.cpp
  io/scope_export.cpp
  sweep/plan.cpp
  sweep/sweep.cpp
  identify/edge.cpp
  identify/measurement.cpp
  identify/identify.cpp
  identify/request.cpp
  identify/loading_curve.cpp
  tune/spec.cpp
  tune/options.cpp
  tune/initial_design.cpp
  tune/problem.cpp
  tune/rank.cpp
  tune/tune.cpp
  io/atomic_file.cpp
  text/file.cpp
  text/csv_reader.cpp
  io/input_file.cpp
  io/output_set.cpp
  io/sim_output.cpp
  io/c_output.cpp
  io/stack_output.cpp
  io/analysis_output.cpp
  io/gnuplot.cpp
  scope/capture.cpp
  scope/readers.cpp
  scope/time_base.cpp
  scope/export.cpp
  fit/least_squares.cpp
  fit/loading_curve.cpp
  io/metrics_json.cpp
  io/csv_rows.cpp
  batch/batch.cpp
  stacks/stack_simulation.cpp
  stacks/delay_search.cpp
  ${SCHEMA_CPP})
target_include_directories(piezo PUBLIC $<BUILD_INTERFACE:${CMAKE_CURRENT_SOURCE_DIR}>
                                        $<INSTALL_INTERFACE:${CMAKE_INSTALL_INCLUDEDIR}/piezo>)
target_include_directories(piezo PRIVATE ${CMAKE_CURRENT_BINARY_DIR}/generated)
if(PIEZO_FAST_BUILD)
  # Precompiled heavy headers, and the library's sources compiled sixteen to a unit (each tool is
  # one unit, apps/CMakeLists.txt; the test program five files to a unit, tests/CMakeLists.txt).
  target_precompile_headers(piezo PRIVATE ${PIEZO_PCH_HEADERS})
  set_target_properties(piezo PROPERTIES UNITY_BUILD ON UNITY_BUILD_BATCH_SIZE 16)
endif()
find_package(OpenMP REQUIRED)
target_link_libraries(piezo PUBLIC
  Eigen3::Eigen NLopt::nlopt nlohmann_json::nlohmann_json fmt::fmt
  SUNDIALS::cvode_shared SUNDIALS::nvecserial_shared SUNDIALS::sunmatrixdense_shared SUNDIALS::sunlinsoldense_shared
  SUNDIALS::sunmatrixband_shared SUNDIALS::sunlinsolband_shared
  SUNDIALS::sunmatrixsparse_shared SUNDIALS::sunlinsolklu_shared
  OpenMP::OpenMP_CXX ${CMAKE_DL_LIBS})
# Batch runs are parallel over variants; the small matrices inside one variant stay serial
# (and every translation unit sees the same Eigen configuration).
target_compile_definitions(piezo PUBLIC EIGEN_DONT_PARALLELIZE)

# Installed as a static library: the tools carry it, so the package ships no private shared
# library (no soname to keep stable while the API is 0.x); consumers get its dependencies
# through piezoConfig.cmake.
add_library(piezo::piezo ALIAS piezo)
install(TARGETS piezo EXPORT piezoTargets ARCHIVE DESTINATION ${CMAKE_INSTALL_LIBDIR})
install(DIRECTORY ${CMAKE_CURRENT_SOURCE_DIR}/ DESTINATION ${CMAKE_INSTALL_INCLUDEDIR}/piezo
        FILES_MATCHING PATTERN "*.hpp")
if(PIEZO_BUILD_FUZZ)
  target_compile_options(piezo PRIVATE ${PIEZO_FUZZ_COVERAGE})
endif()
