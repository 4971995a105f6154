# SPDX-License-Identifier: BSD-3-Clause
sqpose_add_test(sqpose_synth_tests SOURCES synth_test.cpp LIBS sqpose::synth)
