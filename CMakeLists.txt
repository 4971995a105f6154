# SPDX-License-Identifier: BSD-3-Clause
# sqpose: single-view superquadric shape and pose for a wheelchair-mounted arm.
cmake_minimum_required(VERSION 3.25)
project(sqpose VERSION 0.1.0 LANGUAGES C CXX)

set(CMAKE_CXX_STANDARD 20)
set(CMAKE_CXX_STANDARD_REQUIRED ON)
set(CMAKE_CXX_EXTENSIONS OFF)        # -std=c++20, not gnu++20 (where `linux` is a macro)
set(CMAKE_EXPORT_COMPILE_COMMANDS ON)
if(NOT CMAKE_BUILD_TYPE AND NOT CMAKE_CONFIGURATION_TYPES)
  set(CMAKE_BUILD_TYPE RelWithDebInfo CACHE STRING "Build type" FORCE)
endif()

option(SQPOSE_BUILD_TESTS "Build the unit tests" ON)
option(SQPOSE_BUILD_BENCHMARKS "Build the Google Benchmark programs" ON)
option(SQPOSE_SANITIZE "Build everything with ASan + UBSan" OFF)

include(cmake/SqposeOptions.cmake)

find_package(Eigen3 3.4 REQUIRED NO_MODULE)

add_subdirectory(core)
add_subdirectory(hal)
add_subdirectory(board)
add_subdirectory(tools)
add_subdirectory(firmware_app)
add_subdirectory(sim)

if(SQPOSE_BUILD_TESTS)
  enable_testing()
  add_subdirectory(tests)
endif()

include(cmake/SqposePackaging.cmake)

# The arrows between the rooms (docs/architecture.md), checked at configure time.
include(cmake/SqposeLayering.cmake)
sqpose_check_layering()
