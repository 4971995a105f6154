# SPDX-License-Identifier: BSD-3-Clause
# The Kinect v1 driver over libusb (discovery, control channel, iso stream), on the pure
# protocol of depth/kinect_model; compiled on every build.
sqpose_hal_library(sqpose_hal_kinect
  SOURCES src/kinect_depth_source.cpp
  LIBS sqpose::hal_kinect_model PkgConfig::LIBUSB)
add_library(sqpose::hal_kinect ALIAS sqpose_hal_kinect)
