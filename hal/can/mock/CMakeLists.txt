# SPDX-License-Identifier: BSD-3-Clause
sqpose_hal_library(sqpose_hal_can_mock SOURCES src/mock_can_bus.cpp LIBS sqpose::hal)
add_library(sqpose::hal_can_mock ALIAS sqpose_hal_can_mock)
