# SPDX-License-Identifier: BSD-3-Clause
# The scene pipeline end to end: synthetic multi-object frames with ground truth, the real
# OSD and PCL captures (skipped when ../shared is absent), the depth-image readers.
sqpose_add_test(sqpose_scene_eval_tests SOURCES scene_eval_test.cpp
  LIBS sqpose::scene sqpose::synth sqpose::io)
# The depth-image readers (malformed files, real captures) and `sqpose scene`. Writes its
# own 16-bit PNGs with libpng.
find_package(PNG REQUIRED)
sqpose_add_test(sqpose_scene_io_cli_tests SOURCES scene_io_cli_test.cpp
  LIBS sqpose_cli_lib sqpose::io sqpose::synth PNG::PNG)
# The scene tests' rendered frames (tests/core/scene/scene_frames.hpp).
target_include_directories(sqpose_scene_io_cli_tests PRIVATE ${PROJECT_SOURCE_DIR}/tests/core/scene)
