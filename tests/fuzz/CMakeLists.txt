# Every tests/fuzz/fuzz_<name>.cpp is a libFuzzer target linking the piezo library; its seed
# corpus is tests/fuzz/corpus/<name>/. scripts/fuzz.sh builds and runs them all.
file(GLOB PIEZO_FUZZ_SOURCES CONFIGURE_DEPENDS ${CMAKE_CURRENT_SOURCE_DIR}/fuzz_*.cpp)
foreach(src ${PIEZO_FUZZ_SOURCES})
  get_filename_component(name ${src} NAME_WE)
  add_executable(${name} ${src})
  target_link_libraries(${name} PRIVATE piezo)
  target_compile_options(${name} PRIVATE ${PIEZO_FUZZ_COVERAGE})
  target_link_options(${name} PRIVATE -fsanitize=fuzzer)
  target_compile_definitions(${name} PRIVATE PIEZO_SOURCE_DIR="${PROJECT_SOURCE_DIR}")
  set_target_properties(${name} PROPERTIES RUNTIME_OUTPUT_DIRECTORY ${CMAKE_BINARY_DIR}/fuzz)
endforeach()
