# SPDX-License-Identifier: BSD-3-Clause
# Depth-file replay (PNG / PGM / PCD through tools/io); writes its own 16-bit PNGs with
# libpng; counts allocations during preloaded playback.
find_package(PNG REQUIRED)
sqpose_add_test(sqpose_replay_tests
  SOURCES depth_file_replay_test.cpp
  LIBS sqpose::replay sqpose::io PNG::PNG sqpose_alloc_counter)
