# SPDX-License-Identifier: BSD-3-Clause
sqpose_add_test(sqpose_cli_tests SOURCES cli_test.cpp LIBS sqpose_cli_lib)
# `sqpose scene` and the depth-image readers it reads frames with (malformed files, real
# captures). Writes its own 16-bit PNGs with libpng; frames from tests/support.
find_package(PNG REQUIRED)
sqpose_add_test(sqpose_scene_io_cli_tests SOURCES scene_io_cli_test.cpp
  LIBS sqpose_cli_lib sqpose::io sqpose_test_scene_frames PNG::PNG)
