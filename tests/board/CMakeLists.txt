# SPDX-License-Identifier: BSD-3-Clause
sqpose_add_test(sqpose_board_tests
  SOURCES board_description_test.cpp gpio_test.cpp
  LIBS sqpose::board_gpiod sqpose::board_gpio_mock)
