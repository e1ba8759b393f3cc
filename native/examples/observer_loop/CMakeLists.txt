# A 1 kHz control loop's use of the observer, without Python:
#   cmake -S . -B build -Dsensorless_DIR="$(python -c 'import sensorless.core.native as n; print(n.cmake_dir())')"
#   cmake --build build && ./build/observer_loop MODEL LOG OUT
cmake_minimum_required(VERSION 3.18)
project(observer_loop LANGUAGES CXX)
set(CMAKE_CXX_STANDARD 17)
set(CMAKE_CXX_STANDARD_REQUIRED ON)
if(NOT CMAKE_BUILD_TYPE)
  set(CMAKE_BUILD_TYPE Release)
endif()
find_package(sensorless REQUIRED)
add_executable(observer_loop observer_loop.cpp)
target_link_libraries(observer_loop PRIVATE sensorless::sensorless)
