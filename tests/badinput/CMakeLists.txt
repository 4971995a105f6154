# SPDX-License-Identifier: BSD-3-Clause
# The product's edges fed bad input: the real `sqpose`, `sqposed` and `sqposed-sim` binaries
# run as subprocesses on truncated, oversized, NaN-filled, wrong-typed and adversarial files and
# arguments (docs/reliability.md). ctest label: badinput.
if(CMAKE_CROSSCOMPILING)
  # The test forks and execs the target's binaries: not under a user-mode emulator.
  message(STATUS "tests/badinput: not built when cross-compiling (it execs the target's binaries)")
  return()
endif()
add_executable(sqpose_badinput_tests badinput_test.cpp)
target_link_libraries(sqpose_badinput_tests PRIVATE sqpose::io sqpose_test_env GTest::gtest GTest::gtest_main)
target_compile_definitions(sqpose_badinput_tests PRIVATE
  SQPOSE_CLI="$<TARGET_FILE:sqpose>"
  SQPOSED="$<TARGET_FILE:sqposed>"
  SQPOSED_SIM="$<TARGET_FILE:sqposed-sim>"
  SQPOSE_SOURCE_DIR="${PROJECT_SOURCE_DIR}")
add_dependencies(sqpose_badinput_tests sqpose sqposed sqposed-sim)
sqpose_warnings(sqpose_badinput_tests)
gtest_discover_tests(sqpose_badinput_tests DISCOVERY_TIMEOUT 60 PROPERTIES LABELS badinput)
