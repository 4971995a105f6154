# SPDX-License-Identifier: BSD-3-Clause
find_package(GTest REQUIRED)
include(GoogleTest)

# The real captures (SOURCES.md there) are read in place, never copied in; the tests that
# use them skip with a message when the folder is absent. Passed to the tests as
# SQPOSE_SHARED_DATA.
set(SQPOSE_REAL_DATA_DIR "${PROJECT_SOURCE_DIR}/../shared/data/real" CACHE PATH
    "Folder of the real depth captures the tests read (they skip when it is absent)")
get_filename_component(SQPOSE_SHARED_DATA "${SQPOSE_REAL_DATA_DIR}" ABSOLUTE)

# The headers every test parses (gtest and Eigen: about 4 s a file in the ASan build), compiled
# once into a precompiled header that every test reuses. The test targets' flags and
# definitions must match this target's for the compiler to take it (they do: both come
# from sqpose_test_flags); a test that differed would just parse the headers itself.
function(sqpose_test_flags name)
  target_link_libraries(${name} PRIVATE sqpose_test_env GTest::gtest Eigen3::Eigen)
  target_compile_definitions(${name} PRIVATE
    SQPOSE_SHARED_DATA="${SQPOSE_SHARED_DATA}"
    SQPOSE_SOURCE_DIR="${PROJECT_SOURCE_DIR}")
  sqpose_warnings(${name})
endfunction()
add_library(sqpose_test_pch STATIC support/pch.cpp)
sqpose_test_flags(sqpose_test_pch)
target_precompile_headers(sqpose_test_pch PRIVATE
  <gtest/gtest.h> <Eigen/Core> <Eigen/Geometry> <algorithm> <cmath> <cstdint> <string> <vector>)

# sqpose_add_test(NAME SOURCES... [LIBS ...]): one gtest executable, tests discovered.
function(sqpose_add_test name)
  cmake_parse_arguments(T "" "" "SOURCES;LIBS" ${ARGN})
  add_executable(${name} ${T_SOURCES})
  target_link_libraries(${name} PRIVATE ${T_LIBS} GTest::gtest_main)
  sqpose_test_flags(${name})
  target_precompile_headers(${name} REUSE_FROM sqpose_test_pch)
  gtest_discover_tests(${name} DISCOVERY_TIMEOUT 60 ${SQPOSE_TEST_PROPERTIES})
endfunction()

# Cross builds run their tests under an emulator (qemu-user): SQPOSE_EMULATED tells the
# heaviest ones to run a smaller set (support/test_env.hpp).
set(SQPOSE_TEST_PROPERTIES "")
if(CMAKE_CROSSCOMPILING AND CMAKE_CROSSCOMPILING_EMULATOR)
  set(SQPOSE_TEST_PROPERTIES PROPERTIES ENVIRONMENT "SQPOSE_EMULATED=1")
endif()

add_subdirectory(support)
add_subdirectory(core)
add_subdirectory(hal)
add_subdirectory(board)
add_subdirectory(tools)
add_subdirectory(firmware_app)
add_subdirectory(sim)
add_subdirectory(system)
add_subdirectory(accuracy)
add_subdirectory(fuzz)
add_subdirectory(badinput)
if(SQPOSE_BUILD_BENCHMARKS)
  add_subdirectory(bench)
endif()

# The tree itself: no function over 120 lines, no source file over 800 lines in the
# product's folders (scripts/check-sizes; skipped, exit 77, without universal-ctags). A
# look at the source, so the host build runs it, not the cross builds' emulator.
if(NOT CMAKE_CROSSCOMPILING)
  add_test(NAME tree.sizes COMMAND ${PROJECT_SOURCE_DIR}/scripts/check-sizes)
  set_tests_properties(tree.sizes PROPERTIES SKIP_RETURN_CODE 77)
endif()
