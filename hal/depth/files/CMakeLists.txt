# SPDX-License-Identifier: BSD-3-Clause
# Replay of depth files (16-bit depth PNG, raw Kinect PGM, organised PCD) through the
# project's readers in tools/io (libpng, liblzf), so this is its own library: the fakenect
# replay and the Kinect backend do not pull those in.
sqpose_hal_library(sqpose_hal_depth_files SOURCES src/depth_file_replay_source.cpp
  LIBS sqpose::hal_kinect_model sqpose::io)
add_library(sqpose::hal_depth_files ALIAS sqpose_hal_depth_files)
