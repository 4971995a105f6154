# SPDX-License-Identifier: BSD-3-Clause
sqpose_add_test(sqpose_cli_tests SOURCES cli_test.cpp LIBS sqpose_cli_lib)
