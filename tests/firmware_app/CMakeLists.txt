# SPDX-License-Identifier: BSD-3-Clause
# The daemon: configuration, model store, watchdog, end-to-end on the simulated board,
# and the allocation count of its request / track loop.
sqpose_add_test(sqpose_app_tests
  SOURCES config_test.cpp model_store_test.cpp watchdog_test.cpp can_tool_test.cpp
  LIBS sqpose::app_sim sqpose_can_tool)
sqpose_add_test(sqpose_app_sim_tests SOURCES daemon_sim_test.cpp LIBS sqpose::app_sim)
sqpose_add_test(sqpose_app_alloc_tests SOURCES daemon_alloc_test.cpp LIBS sqpose::app_sim sqpose_alloc_counter)
