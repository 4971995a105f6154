# SPDX-License-Identifier: BSD-3-Clause
sqpose_add_test(sqpose_hal_depth_tests
  SOURCES kinect_protocol_test.cpp kinect_reassembler_test.cpp depth_frame_ring_test.cpp
          fakenect_replay_test.cpp
  LIBS sqpose::hal_kinect sqpose::hal_depth_replay)
