# SPDX-License-Identifier: BSD-3-Clause
# The interfaces' own pieces (back-off, clock helpers, descriptor owner); each backend's
# tests in its folder.
sqpose_add_test(sqpose_hal_tests SOURCES backoff_test.cpp clock_test.cpp LIBS sqpose::hal)
add_subdirectory(can)
add_subdirectory(depth)
add_subdirectory(camera)
