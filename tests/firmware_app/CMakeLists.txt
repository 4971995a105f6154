# SPDX-License-Identifier: BSD-3-Clause
# The daemon: configuration, model store, watchdog, the camera, faults and the allocation
# count of its request / track loop (on the simulated board, sim/), and the sqposed
# executable. The end-to-end run and the soak are in tests/sim.
sqpose_add_test(sqpose_app_tests
  SOURCES config_test.cpp model_store_test.cpp watchdog_test.cpp can_tool_test.cpp
  LIBS sqpose::sim sqpose_can_tool)
sqpose_add_test(sqpose_app_camera_tests SOURCES daemon_camera_test.cpp LIBS sqpose::sim)
sqpose_add_test(sqpose_app_fault_tests SOURCES daemon_fault_test.cpp LIBS sqpose::sim)
sqpose_add_test(sqpose_app_alloc_tests SOURCES daemon_alloc_test.cpp LIBS sqpose::sim sqpose_alloc_counter)
# The daemon's parts on their own (no simulated board).
sqpose_add_test(sqpose_app_parts_tests SOURCES request_tracker_test.cpp result_publisher_test.cpp LIBS sqpose::app)

# The executable itself: --check-config, --version, the real board without CAN (its
# refusals of bad arguments, `--board sim` among them: tests/badinput).
# COMMAND names the target (not $<TARGET_FILE:>) so cross builds run it under the emulator.
add_test(NAME sqposed.check_config COMMAND sqposed --check-config ${PROJECT_SOURCE_DIR}/firmware_app/sqposed.conf)
set_tests_properties(sqposed.check_config PROPERTIES PASS_REGULAR_EXPRESSION "sqposed.conf: ok.*can.base_id = 0x680")
add_test(NAME sqposed.check_config_bad COMMAND sqposed --check-config ${CMAKE_CURRENT_SOURCE_DIR}/CMakeLists.txt)
set_tests_properties(sqposed.check_config_bad PROPERTIES WILL_FAIL TRUE)
add_test(NAME sqposed.version COMMAND sqposed --version)
set_tests_properties(sqposed.version PROPERTIES PASS_REGULAR_EXPRESSION "^sqposed [0-9.]+ \\(protocol 1\\)")
add_test(NAME sqposed.real_board_without_can COMMAND sqposed --config ${PROJECT_SOURCE_DIR}/firmware_app/sqposed.conf)
# Without can0 (a host without a CAN interface) the daemon must say so and exit 1 (on a
# board with can0 it would run; ctest does not run it there).
set_tests_properties(sqposed.real_board_without_can PROPERTIES WILL_FAIL TRUE)
# The deployed daemon links no simulator, renderer, tool library or mock (its symbols, nm).
add_test(NAME sqposed.links_no_sim_or_mock
  COMMAND ${CMAKE_COMMAND} -DNM=${CMAKE_NM} -DBINARY=$<TARGET_FILE:sqposed>
          -P ${PROJECT_SOURCE_DIR}/cmake/check_deployed_symbols.cmake)
