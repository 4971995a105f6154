# SPDX-License-Identifier: BSD-3-Clause
# The scene pipeline's unit tests (frames from the renderer) and its allocation count.
sqpose_add_test(sqpose_scene_tests SOURCES scene_test.cpp LIBS sqpose::scene sqpose::synth)
sqpose_add_test(sqpose_scene_alloc_tests SOURCES scene_alloc_test.cpp
  LIBS sqpose::scene sqpose::synth sqpose_alloc_counter)
