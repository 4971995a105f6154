# SPDX-License-Identifier: BSD-3-Clause
# The pure Kinect v1 protocol, no libusb: the GM/RB commands and packet headers, the 11-bit
# format and device clock, frame reassembly and the depth tables. The libusb driver
# (depth/kinect) and the replay sources build on it.
sqpose_hal_library(sqpose_hal_kinect_model
  SOURCES src/kinect_protocol.cpp src/kinect_reassembler.cpp src/depth_convert.cpp
  LIBS sqpose::hal)
add_library(sqpose::hal_kinect_model ALIAS sqpose_hal_kinect_model)
