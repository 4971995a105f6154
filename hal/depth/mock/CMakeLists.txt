# SPDX-License-Identifier: BSD-3-Clause
sqpose_hal_library(sqpose_hal_depth_mock SOURCES src/scripted_depth_source.cpp LIBS sqpose::hal)
add_library(sqpose::hal_depth_mock ALIAS sqpose_hal_depth_mock)
