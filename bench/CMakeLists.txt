add_executable(sim_bench sim_bench.cpp)
target_link_libraries(sim_bench PRIVATE piezo benchmark::benchmark)
target_compile_definitions(sim_bench PRIVATE PIEZO_SOURCE_DIR="${PROJECT_SOURCE_DIR}")
set_target_properties(sim_bench PROPERTIES RUNTIME_OUTPUT_DIRECTORY ${PROJECT_BINARY_DIR}/bin)

add_executable(analysis_bench analysis_bench.cpp)
target_link_libraries(analysis_bench PRIVATE piezo benchmark::benchmark)
target_compile_definitions(analysis_bench PRIVATE PIEZO_SOURCE_DIR="${PROJECT_SOURCE_DIR}")
set_target_properties(analysis_bench PROPERTIES RUNTIME_OUTPUT_DIRECTORY ${PROJECT_BINARY_DIR}/bin)

add_executable(batch_bench batch_bench.cpp)
target_link_libraries(batch_bench PRIVATE piezo benchmark::benchmark)
target_compile_definitions(batch_bench PRIVATE PIEZO_SOURCE_DIR="${PROJECT_SOURCE_DIR}")
set_target_properties(batch_bench PROPERTIES RUNTIME_OUTPUT_DIRECTORY ${PROJECT_BINARY_DIR}/bin)
