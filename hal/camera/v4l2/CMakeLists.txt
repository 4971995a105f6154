# SPDX-License-Identifier: BSD-3-Clause
sqpose_hal_library(sqpose_hal_v4l2 SOURCES src/v4l2_camera.cpp src/v4l2_syscalls.cpp
  LIBS sqpose::hal)
add_library(sqpose::hal_v4l2 ALIAS sqpose_hal_v4l2)
