# SPDX-License-Identifier: BSD-3-Clause
# Accuracy evaluations of core against ground truth (not unit tests of one room): the fits
# on the project's Kinect-like renders and on real captures, and the scene pipeline end to
# end on synthetic multi-object frames and the real OSD and PCL captures (the real ones
# skipped when SQPOSE_REAL_DATA_DIR is absent). scripts/behaviour-dump runs
# sqpose_scene_eval_tests by name.
sqpose_add_test(sqpose_fit_accuracy_tests SOURCES fit_accuracy_test.cpp LIBS sqpose::core sqpose::synth sqpose::io)
sqpose_add_test(sqpose_scene_eval_tests SOURCES scene_eval_test.cpp
  LIBS sqpose::scene sqpose::synth sqpose::io)
