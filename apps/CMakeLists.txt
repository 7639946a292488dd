add_subdirectory(piezo-sim)
add_subdirectory(piezo-sweep)
