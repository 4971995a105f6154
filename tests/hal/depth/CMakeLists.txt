# SPDX-License-Identifier: BSD-3-Clause
sqpose_add_test(sqpose_hal_depth_tests
  SOURCES kinect_protocol_test.cpp kinect_reassembler_test.cpp depth_frame_ring_test.cpp
          fakenect_replay_test.cpp
  LIBS sqpose::hal_kinect_model sqpose::hal_depth_replay sqpose::hal_depth_mock)

# The real libusb backend against a fake camera under umockdev: needs umockdev's preload
# library in LD_PRELOAD. In sanitizer builds ASan's runtime must come first in that list.
if(CMAKE_CROSSCOMPILING)
  # umockdev's preload library works by LD_PRELOAD into the test process; under qemu-user
  # it would be preloaded into qemu itself. Host builds run these tests.
  add_test(NAME kinect_umockdev.skipped_when_cross_compiling COMMAND sh -c
    "echo 'SKIPPED: the umockdev Kinect tests run on host builds only (LD_PRELOAD cannot reach a qemu-user guest)'; exit 77")
  set_tests_properties(kinect_umockdev.skipped_when_cross_compiling PROPERTIES SKIP_RETURN_CODE 77)
  return()
endif()
find_package(PkgConfig REQUIRED)
pkg_check_modules(UMOCKDEV REQUIRED IMPORTED_TARGET umockdev-1.0)
find_library(UMOCKDEV_PRELOAD NAMES libumockdev-preload.so.0 libumockdev-preload.so REQUIRED)
add_executable(sqpose_hal_kinect_umockdev_tests kinect_umockdev_test.cpp)
target_link_libraries(sqpose_hal_kinect_umockdev_tests PRIVATE
  sqpose::hal_kinect sqpose_test_env PkgConfig::UMOCKDEV GTest::gtest GTest::gtest_main)
sqpose_warnings(sqpose_hal_kinect_umockdev_tests)
set(umockdev_preload "${UMOCKDEV_PRELOAD}")
if(SQPOSE_SANITIZE)
  execute_process(COMMAND ${CMAKE_CXX_COMPILER} -print-file-name=libasan.so
                  OUTPUT_VARIABLE asan_runtime OUTPUT_STRIP_TRAILING_WHITESPACE)
  set(umockdev_preload "${asan_runtime}:${UMOCKDEV_PRELOAD}")
endif()
gtest_discover_tests(sqpose_hal_kinect_umockdev_tests DISCOVERY_TIMEOUT 60
  PROPERTIES ENVIRONMENT "LD_PRELOAD=${umockdev_preload}" TIMEOUT 120)
