add_executable(piezo-sweep main.cpp run_commands.cpp merge_command.cpp)
target_link_libraries(piezo-sweep PRIVATE piezo CLI11::CLI11)
set_target_properties(piezo-sweep PROPERTIES RUNTIME_OUTPUT_DIRECTORY ${PROJECT_BINARY_DIR}/bin)
