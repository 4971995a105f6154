# SPDX-License-Identifier: BSD-3-Clause
# The simulated board (sim/): the daemon end to end on simulated time, the soak, and the
# sqposed-sim executable (its main job, TRACK, the soak, and the daemon's signals).
# The ramp frame shared with the scene tests (tests/support/scene_frames.hpp).
sqpose_add_test(sqpose_sim_tests SOURCES daemon_sim_test.cpp LIBS sqpose::sim sqpose_test_scene_frames)
# The soak: 100 requests by default; SQPOSE_SOAK_REQUESTS=N for a long run.
sqpose_add_test(sqpose_sim_soak_tests SOURCES daemon_soak_test.cpp LIBS sqpose::sim sqpose_alloc_counter)

# The executable. COMMAND names the target (not $<TARGET_FILE:>) so cross builds run it
# under the emulator.
add_test(NAME sqposed_sim.locate COMMAND sqposed-sim)
set_tests_properties(sqposed_sim.locate PROPERTIES
  PASS_REGULAR_EXPRESSION "PM result: committed tag 1.*decoded from CAN.*object 0 of 3 \\(nearest: object 0\\); centre error [0-9]\\.[0-9] mm")
add_test(NAME sqposed_sim.track COMMAND sqposed-sim --command track --frame camera)
add_test(NAME sqposed_sim.version COMMAND sqposed-sim --version)
set_tests_properties(sqposed_sim.version PROPERTIES PASS_REGULAR_EXPRESSION "^sqposed-sim [0-9.]+ \\(protocol 1\\)")
# The soak through the executable, short (the long run: sqposed-sim --soak 100000).
add_test(NAME sqposed_sim.soak COMMAND sqposed-sim --soak 30)
set_tests_properties(sqposed_sim.soak PROPERTIES PASS_REGULAR_EXPRESSION "soak done: [0-9]+ requests .* 0 lost, [0-9]+ results, 0 wrong")
# SIGHUP reloads nothing and does not stop the daemon; SIGTERM stops it: the daemon's
# signal handling (firmware_app's signals.hpp, as on the board) under the soak (a shell
# script around the executable: not under a cross build's emulator).
if(NOT CMAKE_CROSSCOMPILING)
  add_test(NAME sqposed.sighup_reloads_nothing COMMAND sh ${CMAKE_CURRENT_SOURCE_DIR}/sighup_test.sh $<TARGET_FILE:sqposed-sim>)
  set_tests_properties(sqposed.sighup_reloads_nothing PROPERTIES TIMEOUT 300)
endif()
