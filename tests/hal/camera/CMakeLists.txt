# SPDX-License-Identifier: BSD-3-Clause
sqpose_add_test(sqpose_hal_camera_tests
  SOURCES camera_contract_test.cpp v4l2_camera_test.cpp
  LIBS sqpose::hal_v4l2 sqpose::hal_camera_mock)
