# SPDX-License-Identifier: BSD-3-Clause
# Kinect v1 over libusb: the pure protocol pieces (headers, reassembly, 11-bit, depth
# tables) and the device code, in one library; the device code is compiled on every build.
sqpose_hal_library(sqpose_hal_kinect
  SOURCES src/kinect_protocol.cpp src/kinect_reassembler.cpp src/depth_convert.cpp
          src/kinect_depth_source.cpp
  LIBS sqpose::hal PkgConfig::LIBUSB)
add_library(sqpose::hal_kinect ALIAS sqpose_hal_kinect)
