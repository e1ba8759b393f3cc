# C++ timings for `make bench` (benchmarks/bench_native.py builds and runs this): the native
# terms pass and observer update against Pinocchio's own crba + Coriolis matrix + gravity, in
# one process, on the same model and samples.
cmake_minimum_required(VERSION 3.18)
project(sensorless_bench LANGUAGES CXX)
set(CMAKE_CXX_STANDARD 17)
set(CMAKE_CXX_STANDARD_REQUIRED ON)
if(NOT CMAKE_BUILD_TYPE)
  set(CMAKE_BUILD_TYPE Release)
endif()
list(APPEND CMAKE_PREFIX_PATH "${CMEEL_PREFIX}")
find_package(pinocchio REQUIRED)
find_package(sensorless REQUIRED)
add_executable(bench_terms bench_terms.cpp)
target_link_libraries(bench_terms PRIVATE sensorless::sensorless pinocchio::pinocchio_default)
