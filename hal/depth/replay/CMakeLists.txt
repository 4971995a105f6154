# SPDX-License-Identifier: BSD-3-Clause
sqpose_hal_library(sqpose_hal_depth_replay SOURCES src/fakenect_replay_source.cpp
  LIBS sqpose::hal_kinect_model)
add_library(sqpose::hal_depth_replay ALIAS sqpose_hal_depth_replay)
