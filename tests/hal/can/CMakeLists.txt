# SPDX-License-Identifier: BSD-3-Clause
# One contract suite for CanLink, run against every implementation that runs on any Linux host
# (SocketCanLink over a socketpair, the mock bus), plus backend-specific tests.
sqpose_add_test(sqpose_hal_can_tests
  SOURCES can_link_contract_test.cpp can_error_test.cpp socketcan_link_test.cpp
  LIBS sqpose::hal_socketcan sqpose::hal_can_mock)
