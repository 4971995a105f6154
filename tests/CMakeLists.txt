# SPDX-License-Identifier: BSD-3-Clause
find_package(GTest REQUIRED)
include(GoogleTest)

# The real captures live beside the project, read in place, never copied in.
get_filename_component(SQPOSE_SHARED_DATA "${PROJECT_SOURCE_DIR}/../shared/data/real" ABSOLUTE)

# sqpose_add_test(NAME SOURCES... [LIBS ...]): one gtest executable, tests discovered.
function(sqpose_add_test name)
  cmake_parse_arguments(T "" "" "SOURCES;LIBS" ${ARGN})
  add_executable(${name} ${T_SOURCES})
  target_link_libraries(${name} PRIVATE ${T_LIBS} sqpose_test_env GTest::gtest GTest::gtest_main)
  target_compile_definitions(${name} PRIVATE
    SQPOSE_SHARED_DATA="${SQPOSE_SHARED_DATA}"
    SQPOSE_SOURCE_DIR="${PROJECT_SOURCE_DIR}")
  sqpose_warnings(${name})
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
add_subdirectory(protocol)
add_subdirectory(firmware_app)
add_subdirectory(system)
add_subdirectory(fuzz)
add_subdirectory(badinput)
if(SQPOSE_BUILD_BENCHMARKS)
  add_subdirectory(bench)
endif()
