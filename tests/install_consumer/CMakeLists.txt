# A tiny project built against an installed piezo (tests/install_test.sh).
cmake_minimum_required(VERSION 3.22)
project(piezo_consumer LANGUAGES CXX)
set(CMAKE_CXX_STANDARD 20)
find_package(piezo 0.1 REQUIRED)
add_executable(consumer main.cpp)
target_link_libraries(consumer PRIVATE piezo::piezo)
