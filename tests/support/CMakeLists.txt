# SPDX-License-Identifier: BSD-3-Clause
# Test support: the allocation counter (replaces global operator new/delete and malloc).
add_library(sqpose_alloc_counter STATIC alloc_counter.cpp)
target_include_directories(sqpose_alloc_counter PUBLIC ${CMAKE_CURRENT_SOURCE_DIR})
sqpose_warnings(sqpose_alloc_counter)

# What the tests run on (test_env.hpp: SQPOSE_EMULATED, set by ctest for cross builds).
add_library(sqpose_test_env INTERFACE)
target_include_directories(sqpose_test_env INTERFACE ${CMAKE_CURRENT_SOURCE_DIR})
