# SPDX-License-Identifier: BSD-3-Clause
# The Kinect v1 driver over libusb, on the pure protocol of depth/kinect_model: discovery
# (finding and claiming the camera), the control channel (GM/RB commands), the iso stream
# (transfers, event thread, reassembly into the ring) and the source that joins them.
# Compiled on every build.
sqpose_hal_library(sqpose_hal_kinect
  SOURCES src/usb.cpp src/discovery.cpp src/control_channel.cpp src/iso_stream.cpp
          src/kinect_depth_source.cpp
  LIBS sqpose::hal_kinect_model PkgConfig::LIBUSB)
add_library(sqpose::hal_kinect ALIAS sqpose_hal_kinect)
