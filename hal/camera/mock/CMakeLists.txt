# SPDX-License-Identifier: BSD-3-Clause
sqpose_hal_library(sqpose_hal_camera_mock SOURCES src/image_sequence_camera.cpp LIBS sqpose::hal)
add_library(sqpose::hal_camera_mock ALIAS sqpose_hal_camera_mock)
