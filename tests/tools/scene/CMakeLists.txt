# SPDX-License-Identifier: BSD-3-Clause
# The scene pipeline end to end: synthetic multi-object frames with ground truth, the real
# OSD and PCL captures (skipped when ../shared is absent), the depth-image readers.
sqpose_add_test(sqpose_scene_eval_tests SOURCES scene_eval_test.cpp
  LIBS sqpose::scene sqpose::synth sqpose::io)
