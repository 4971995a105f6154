# SPDX-License-Identifier: BSD-3-Clause
# Tests of sqpose::io (PCD/PLY readers and writers; the depth-image readers are tested
# with `sqpose scene`, tests/tools/cli). The round trips also call liblzf directly to
# check the binary_compressed layout the writer produces.
sqpose_add_test(sqpose_io_tests SOURCES round_trip_test.cpp malformed_test.cpp real_capture_test.cpp
  LIBS sqpose::io)
if(NOT TARGET liblzf::liblzf)
  find_package(liblzf CONFIG REQUIRED)
endif()
target_link_libraries(sqpose_io_tests PRIVATE liblzf::liblzf)
