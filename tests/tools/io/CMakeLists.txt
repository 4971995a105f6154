# SPDX-License-Identifier: BSD-3-Clause
# Tests of sqpose::io (PCD/PLY readers and writers). The test also calls liblzf directly
# to check the binary_compressed layout the writer produces.
sqpose_add_test(sqpose_io_tests SOURCES io_test.cpp LIBS sqpose::io)
if(NOT TARGET liblzf::liblzf)
  find_package(liblzf CONFIG REQUIRED)
endif()
target_link_libraries(sqpose_io_tests PRIVATE liblzf::liblzf)
