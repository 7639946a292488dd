# Google Benchmark targets, one per hot path; binaries land in build/bin.
set(PIEZO_BENCHES sim_bench analysis_bench sweep_bench scope_bench fit_bench batch_bench tune_bench stacks_bench)
foreach(b ${PIEZO_BENCHES})
  add_executable(${b} ${b}.cpp)
  target_link_libraries(${b} PRIVATE piezo benchmark::benchmark)
  target_compile_definitions(${b} PRIVATE PIEZO_SOURCE_DIR="${PROJECT_SOURCE_DIR}")
  set_target_properties(${b} PROPERTIES RUNTIME_OUTPUT_DIRECTORY ${PROJECT_BINARY_DIR}/bin)
endforeach()
