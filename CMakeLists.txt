# The native core of sensorless (C++17), built by `pip install` through scikit-build-core.
# Links the Pinocchio C++ library that the `pin` wheel ships (cmeel.prefix in site-packages)
# and installs, next to the Python package: the extension `sensorless._native`, the shared
# library `libsensorless`, its header and a CMake package (`find_package(sensorless)`).
cmake_minimum_required(VERSION 3.18)
project(sensorless VERSION ${SKBUILD_PROJECT_VERSION} LANGUAGES CXX)
if(NOT PROJECT_VERSION)
  set(PROJECT_VERSION 0.0.0)
endif()

set(CMAKE_CXX_STANDARD 17)
set(CMAKE_CXX_STANDARD_REQUIRED ON)
set(CMAKE_CXX_EXTENSIONS OFF)
if(NOT CMAKE_BUILD_TYPE)
  set(CMAKE_BUILD_TYPE Release)
endif()

# Pinocchio and its dependencies (Eigen from cmeel-eigen, Boost, urdfdom, coal) live under
# `python -m cmeel cmake`; scikit-build-core runs CMake with the build environment's Python.
find_package(Python 3.11 REQUIRED COMPONENTS Interpreter Development.Module NumPy)
if(NOT CMEEL_PREFIX)
  execute_process(
    COMMAND "${Python_EXECUTABLE}" -m cmeel cmake
    OUTPUT_VARIABLE CMEEL_PREFIX OUTPUT_STRIP_TRAILING_WHITESPACE COMMAND_ERROR_IS_FATAL ANY)
endif()
list(APPEND CMAKE_PREFIX_PATH "${CMEEL_PREFIX}")
find_package(pinocchio REQUIRED)

# The pin wheel is built for generic x86-64: code built for a wider vector unit must keep
# Eigen's alignment at 16 bytes, or Pinocchio's Data is freed with the wrong alignment.
option(SENSORLESS_MARCH_NATIVE "Build the native core with -march=native" OFF)

# inside the wheel the C++ package sits in the Python package's folder (site-packages/sensorless)
if(SKBUILD)
  set(SENSORLESS_PREFIX sensorless)
else()
  set(SENSORLESS_PREFIX .)
endif()

add_library(sensorless SHARED native/src/arm_dynamics.cpp native/src/observer.cpp)
add_library(sensorless::sensorless ALIAS sensorless)
target_include_directories(sensorless PUBLIC
  $<BUILD_INTERFACE:${CMAKE_CURRENT_SOURCE_DIR}/native/include>
  $<INSTALL_INTERFACE:${SENSORLESS_PREFIX}/include>)
target_link_libraries(sensorless PRIVATE pinocchio::pinocchio_default pinocchio::pinocchio_parsers)
target_compile_definitions(sensorless PRIVATE SENSORLESS_VERSION="${PROJECT_VERSION}")
# the Python arithmetic, operation by operation: no fused multiply-add contraction
target_compile_options(sensorless PRIVATE -ffp-contract=off -Wall -Wextra)
if(SENSORLESS_MARCH_NATIVE)
  target_compile_options(sensorless PRIVATE -march=native)
  target_compile_definitions(sensorless PRIVATE EIGEN_MAX_ALIGN_BYTES=16)
endif()

if(SKBUILD)
  # installed into site-packages/sensorless/: find Pinocchio's libraries in cmeel.prefix
  set_target_properties(sensorless PROPERTIES INSTALL_RPATH "$ORIGIN/../../cmeel.prefix/lib")

  find_package(nanobind CONFIG REQUIRED)
  nanobind_add_module(_native NB_STATIC native/python/module.cpp)
  target_link_libraries(_native PRIVATE sensorless Python::NumPy)
  set_target_properties(_native PROPERTIES INSTALL_RPATH "$ORIGIN/lib")
  install(TARGETS _native LIBRARY DESTINATION sensorless)
endif()

include(CMakePackageConfigHelpers)
install(TARGETS sensorless EXPORT sensorlessTargets
  LIBRARY DESTINATION ${SENSORLESS_PREFIX}/lib
  INCLUDES DESTINATION ${SENSORLESS_PREFIX}/include)
install(DIRECTORY native/include/ DESTINATION ${SENSORLESS_PREFIX}/include)
install(EXPORT sensorlessTargets NAMESPACE sensorless::
  DESTINATION ${SENSORLESS_PREFIX}/lib/cmake/sensorless)
configure_package_config_file(native/cmake/sensorlessConfig.cmake.in
  "${CMAKE_CURRENT_BINARY_DIR}/sensorlessConfig.cmake"
  INSTALL_DESTINATION ${SENSORLESS_PREFIX}/lib/cmake/sensorless)
write_basic_package_version_file("${CMAKE_CURRENT_BINARY_DIR}/sensorlessConfigVersion.cmake"
  VERSION ${PROJECT_VERSION} COMPATIBILITY SameMinorVersion)
install(FILES "${CMAKE_CURRENT_BINARY_DIR}/sensorlessConfig.cmake"
  "${CMAKE_CURRENT_BINARY_DIR}/sensorlessConfigVersion.cmake"
  DESTINATION ${SENSORLESS_PREFIX}/lib/cmake/sensorless)
