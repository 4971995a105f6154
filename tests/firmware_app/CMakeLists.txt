# SPDX-License-Identifier: BSD-3-Clause
# The daemon: configuration, model store, watchdog, end-to-end on the simulated board,
# and the allocation count of its request / track loop.
sqpose_add_test(sqpose_app_tests
  SOURCES config_test.cpp model_store_test.cpp watchdog_test.cpp can_tool_test.cpp
  LIBS sqpose::app_sim sqpose_can_tool)
# The daemon's parts on their own (no simulated board).
sqpose_add_test(sqpose_app_parts_tests SOURCES request_tracker_test.cpp result_publisher_test.cpp LIBS sqpose::app)
sqpose_add_test(sqpose_app_sim_tests SOURCES daemon_sim_test.cpp LIBS sqpose::app_sim)
# The ramp frame shared with the scene tests (tests/core/scene/scene_frames.hpp).
target_include_directories(sqpose_app_sim_tests PRIVATE ${PROJECT_SOURCE_DIR}/tests/core/scene)
sqpose_add_test(sqpose_app_camera_tests SOURCES daemon_camera_test.cpp LIBS sqpose::app_sim)
sqpose_add_test(sqpose_app_fault_tests SOURCES daemon_fault_test.cpp LIBS sqpose::app_sim)
sqpose_add_test(sqpose_app_alloc_tests SOURCES daemon_alloc_test.cpp LIBS sqpose::app_sim sqpose_alloc_counter)
# The soak: 100 requests by default; SQPOSE_SOAK_REQUESTS=N for a long run.
sqpose_add_test(sqpose_app_soak_tests SOURCES daemon_soak_test.cpp LIBS sqpose::app_sim sqpose_alloc_counter)

# The executable itself: the simulated board's main job, --check-config, --version.
# COMMAND names the target (not $<TARGET_FILE:>) so cross builds run it under the emulator.
add_test(NAME sqposed.board_sim COMMAND sqposed --board sim)
set_tests_properties(sqposed.board_sim PROPERTIES
  PASS_REGULAR_EXPRESSION "PM result: committed tag 1.*decoded from CAN.*object 0 of 3 \\(nearest: object 0\\); centre error [0-9]\\.[0-9] mm")
add_test(NAME sqposed.board_sim_track COMMAND sqposed --board sim --command track --frame camera)
add_test(NAME sqposed.check_config COMMAND sqposed --check-config ${PROJECT_SOURCE_DIR}/firmware_app/sqposed.conf)
set_tests_properties(sqposed.check_config PROPERTIES PASS_REGULAR_EXPRESSION "sqposed.conf: ok.*can.base_id = 0x680")
add_test(NAME sqposed.check_config_bad COMMAND sqposed --check-config ${CMAKE_CURRENT_SOURCE_DIR}/CMakeLists.txt)
set_tests_properties(sqposed.check_config_bad PROPERTIES WILL_FAIL TRUE)
add_test(NAME sqposed.version COMMAND sqposed --version)
set_tests_properties(sqposed.version PROPERTIES PASS_REGULAR_EXPRESSION "^sqposed [0-9.]+ \\(protocol 1\\)")
add_test(NAME sqposed.real_board_without_can COMMAND sqposed --config ${PROJECT_SOURCE_DIR}/firmware_app/sqposed.conf)
# This machine has no AF_CAN: the daemon must say so and exit 1 (on a board with can0 it
# would run; ctest does not run it there).
set_tests_properties(sqposed.real_board_without_can PROPERTIES WILL_FAIL TRUE)
# SIGHUP reloads nothing and does not stop the daemon; SIGTERM stops it (a shell script
# around the executable: not under a cross build's emulator).
if(NOT CMAKE_CROSSCOMPILING)
  add_test(NAME sqposed.sighup_reloads_nothing COMMAND sh ${CMAKE_CURRENT_SOURCE_DIR}/sighup_test.sh $<TARGET_FILE:sqposed>)
  set_tests_properties(sqposed.sighup_reloads_nothing PROPERTIES TIMEOUT 300)
endif()
# The soak through the executable, short (the long run: sqposed --board sim --soak 100000).
add_test(NAME sqposed.board_sim_soak COMMAND sqposed --board sim --soak 30)
set_tests_properties(sqposed.board_sim_soak PROPERTIES PASS_REGULAR_EXPRESSION "soak done: [0-9]+ requests .* 0 lost, [0-9]+ results, 0 wrong")
