# SPDX-License-Identifier: BSD-3-Clause
# Accuracy of the fits on the project's Kinect-like renders and on real captures.
sqpose_add_test(sqpose_fit_accuracy_tests SOURCES fit_accuracy_test.cpp LIBS sqpose::core sqpose::synth sqpose::io)
