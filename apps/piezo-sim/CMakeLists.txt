add_executable(piezo-sim main.cpp run_command.cpp analyze_command.cpp config_command.cpp)
target_link_libraries(piezo-sim PRIVATE piezo CLI11::CLI11)
set_target_properties(piezo-sim PROPERTIES RUNTIME_OUTPUT_DIRECTORY ${PROJECT_BINARY_DIR}/bin)
install(TARGETS piezo-sim RUNTIME DESTINATION ${CMAKE_INSTALL_BINDIR})
