# The native core of sensorless (C++17), built by `pip install` through scikit-build-core.
# Links the Pinocchio C++ library that the `pin` wheel ships (cmeel.prefix in site-packages)
# and installs, next to the Python package: the extension `sensorless._native`, the shared
# library `libsensorless`, its header and a CMake package (`find_package(sensorless)`).
# A plain CMake build (no Python package) also works, for a C++-only user:
#   cmake -S . -B build -DCMEEL_PREFIX="$(python -m cmeel cmake)" && cmake --build build
#   cmake --install build --prefix /opt/sensorless
cmake_minimum_required(VERSION 3.18)
# the version is written once, in pyproject.toml
file(STRINGS pyproject.toml _version REGEX "^version = ")
string(REGEX REPLACE "^version = \"([0-9.]+)\".*" "\\1" _version "${_version}")
project(sensorless VERSION ${_version} LANGUAGES CXX)

set(CMAKE_CXX_STANDARD 17)
set(CMAKE_CXX_STANDARD_REQUIRED ON)
set(CMAKE_CXX_EXTENSIONS OFF)
if(NOT CMAKE_BUILD_TYPE)
  set(CMAKE_BUILD_TYPE Release)
endif()

# Pinocchio and its dependencies (Eigen from cmeel-eigen, Boost, urdfdom, coal) live under
# `python -m cmeel cmake`; scikit-build-core runs CMake with the build environment's Python.
if(SKBUILD)  # the extension module: Python headers and NumPy's C API
  find_package(Python 3.11 REQUIRED COMPONENTS Interpreter Development.Module NumPy)
endif()
if(NOT CMEEL_PREFIX)  # only to ask where the pin wheel put Pinocchio
  find_package(Python 3.11 REQUIRED COMPONENTS Interpreter)
  execute_process(
    COMMAND "${Python_EXECUTABLE}" -m cmeel cmake
    OUTPUT_VARIABLE CMEEL_PREFIX OUTPUT_STRIP_TRAILING_WHITESPACE COMMAND_ERROR_IS_FATAL ANY)
endif()
if(NOT EXISTS "${CMEEL_PREFIX}/lib/cmake/pinocchio")
  message(FATAL_ERROR "no Pinocchio under CMEEL_PREFIX=${CMEEL_PREFIX}: pip install pin, then"
                      " pass -DCMEEL_PREFIX=\"$(python -m cmeel cmake)\"")
endif()
list(APPEND CMAKE_PREFIX_PATH "${CMEEL_PREFIX}")
find_package(pinocchio REQUIRED)

# Built for the generic x86-64 of the pin wheel, no -march=native: Pinocchio's templates are
# instantiated both in libpinocchio and here, and must agree on every layout. A build with
# -march=native and EIGEN_MAX_ALIGN_BYTES=16 (the usual cure) still crashed here, freeing
# pinocchio::Data in ArmDynamics' constructor; the portable build is 0.34 µs per update.

# inside the wheel the C++ package sits in the Python package's folder (site-packages/sensorless)
if(SKBUILD)
  set(SENSORLESS_LIBDIR sensorless/lib)
  set(SENSORLESS_INCLUDEDIR sensorless/include)
else()
  include(GNUInstallDirs)
  set(SENSORLESS_LIBDIR ${CMAKE_INSTALL_LIBDIR})
  set(SENSORLESS_INCLUDEDIR ${CMAKE_INSTALL_INCLUDEDIR})
endif()
set(SENSORLESS_CMAKEDIR ${SENSORLESS_LIBDIR}/cmake/sensorless)

add_library(sensorless SHARED native/src/arm_dynamics.cpp native/src/observer.cpp)
add_library(sensorless::sensorless ALIAS sensorless)
target_include_directories(sensorless PUBLIC
  $<BUILD_INTERFACE:${CMAKE_CURRENT_SOURCE_DIR}/native/include>
  $<INSTALL_INTERFACE:${SENSORLESS_INCLUDEDIR}>)
target_link_libraries(sensorless PRIVATE pinocchio::pinocchio_default pinocchio::pinocchio_parsers)
target_compile_definitions(sensorless PRIVATE SENSORLESS_VERSION="${PROJECT_VERSION}")
# the Python arithmetic, operation by operation: no fused multiply-add contraction
target_compile_options(sensorless PRIVATE -ffp-contract=off -Wall -Wextra)

if(NOT SKBUILD)  # installed elsewhere: keep the run path to the Pinocchio it linked
  get_target_property(_pinocchio_lib pinocchio::pinocchio_default LOCATION)
  get_filename_component(_pinocchio_libdir "${_pinocchio_lib}" DIRECTORY)
  set_target_properties(sensorless PROPERTIES INSTALL_RPATH "${_pinocchio_libdir}")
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
  LIBRARY DESTINATION ${SENSORLESS_LIBDIR}
  INCLUDES DESTINATION ${SENSORLESS_INCLUDEDIR})
install(DIRECTORY native/include/ DESTINATION ${SENSORLESS_INCLUDEDIR})
install(EXPORT sensorlessTargets NAMESPACE sensorless:: DESTINATION ${SENSORLESS_CMAKEDIR})
configure_package_config_file(native/cmake/sensorlessConfig.cmake.in
  "${CMAKE_CURRENT_BINARY_DIR}/sensorlessConfig.cmake"
  INSTALL_DESTINATION ${SENSORLESS_CMAKEDIR})
write_basic_package_version_file("${CMAKE_CURRENT_BINARY_DIR}/sensorlessConfigVersion.cmake"
  VERSION ${PROJECT_VERSION} COMPATIBILITY SameMinorVersion)
install(FILES "${CMAKE_CURRENT_BINARY_DIR}/sensorlessConfig.cmake"
  "${CMAKE_CURRENT_BINARY_DIR}/sensorlessConfigVersion.cmake"
  DESTINATION ${SENSORLESS_CMAKEDIR})
