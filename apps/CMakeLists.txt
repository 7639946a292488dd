add_subdirectory(piezo-sim)
