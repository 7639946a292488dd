add_subdirectory(piezo-sim)
add_subdirectory(piezo-sweep)
add_subdirectory(piezo-fit)
add_subdirectory(piezo-tune)
if(PIEZO_FAST_BUILD)
  target_precompile_headers(piezo-sim PRIVATE <CLI/CLI.hpp> ${PIEZO_PCH_HEADERS})
  foreach(app piezo-sweep piezo-fit piezo-tune)
    target_precompile_headers(${app} REUSE_FROM piezo-sim)
  endforeach()
  # One translation unit per tool: CLI11 is header-only, and each file that registers options
  # compiles and optimises its App code again (about 8 s per file; a tool has up to six).
  set_target_properties(piezo-sim piezo-sweep piezo-fit piezo-tune PROPERTIES UNITY_BUILD ON UNITY_BUILD_BATCH_SIZE 0)
endif()
