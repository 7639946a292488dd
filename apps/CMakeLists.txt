add_subdirectory(piezo-sim)
add_subdirectory(piezo-sweep)
add_subdirectory(piezo-fit)
add_subdirectory(piezo-tune)
