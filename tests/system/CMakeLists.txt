# SPDX-License-Identifier: BSD-3-Clause
# System tests: Debian's own kernel booted under qemu-system-x86_64 (TCG) with an initramfs
# built from this build's binaries, running the real backends against real kernel drivers
# (vcan, vivid, vhci-hcd + an emulated Kinect over USB/IP, gpio-sim) and the daemon end to
# end. See docs/system-tests.md. The kernel, busybox-static and the gpio-sim sources come
# from scripts/setup-system (called by scripts/setup); without them the tests fail and say
# so. ctest label: system.
if(CMAKE_CROSSCOMPILING OR NOT CMAKE_SYSTEM_PROCESSOR MATCHES "x86_64|AMD64")
  return()  # the guest is x86-64 (an aarch64 guest is a later step: docs/system-tests.md)
endif()
if(SQPOSE_FUZZ)
  return()  # the fuzz preset builds the fuzzers only
endif()

find_package(Threads REQUIRED)

# ---- programs that run in the guest ----
add_library(sqpose_usbip_kinect STATIC guest/usbip_kinect.cpp)
target_link_libraries(sqpose_usbip_kinect PUBLIC sqpose::hal_kinect)
sqpose_warnings(sqpose_usbip_kinect)

function(sqpose_system_guest_test name)
  cmake_parse_arguments(T "" "" "SOURCES;LIBS" ${ARGN})
  add_executable(${name} ${T_SOURCES})
  target_link_libraries(${name} PRIVATE ${T_LIBS} GTest::gtest GTest::gtest_main)
  sqpose_warnings(${name})
endfunction()

sqpose_system_guest_test(sqpose_system_can_tests SOURCES guest/can_system_test.cpp LIBS sqpose::hal_socketcan)
sqpose_system_guest_test(sqpose_system_v4l2_tests SOURCES guest/v4l2_system_test.cpp LIBS sqpose::hal_v4l2)
sqpose_system_guest_test(sqpose_system_gpio_tests SOURCES guest/gpio_system_test.cpp LIBS sqpose::board_gpiod)
sqpose_system_guest_test(sqpose_system_kinect_tests SOURCES guest/kinect_system_test.cpp
  LIBS sqpose_usbip_kinect Threads::Threads)

add_executable(sqpose-usbip-kinect guest/usbip_kinect_main.cpp)
target_link_libraries(sqpose-usbip-kinect PRIVATE sqpose_usbip_kinect)
sqpose_warnings(sqpose-usbip-kinect)
add_executable(sqpose-system-arm guest/arm_frames.cpp)
target_link_libraries(sqpose-system-arm PRIVATE sqpose::protocol)
sqpose_warnings(sqpose-system-arm)

# ---- host side: the scene, the boot, the checks ----
add_executable(sqpose_system_scene host/system_scene.cpp)
target_link_libraries(sqpose_system_scene PRIVATE sqpose::sim)
sqpose_warnings(sqpose_system_scene)

set(guest_programs sqposed sqpose-can sqpose-usbip-kinect sqpose-system-arm
  sqpose_system_can_tests sqpose_system_v4l2_tests sqpose_system_gpio_tests sqpose_system_kinect_tests)
set(manifest "")
foreach(t IN LISTS guest_programs)
  string(APPEND manifest "$<TARGET_FILE:${t}>\n")
endforeach()
file(GENERATE OUTPUT ${CMAKE_CURRENT_BINARY_DIR}/guest-programs.txt CONTENT "${manifest}")

set(out ${CMAKE_CURRENT_BINARY_DIR}/out)
set(run_vm ${CMAKE_CURRENT_SOURCE_DIR}/run-vm.sh)
# SQPOSE_SYSTEM_ONLY (environment) runs a subset of the guest's scenarios, e.g. "can,gpio".
add_test(NAME system.vm
  COMMAND ${run_vm} --source ${PROJECT_SOURCE_DIR} --build ${CMAKE_CURRENT_BINARY_DIR}
          --scene $<TARGET_FILE:sqpose_system_scene> --programs ${CMAKE_CURRENT_BINARY_DIR}/guest-programs.txt
          --out ${out})
# The VM takes both cores while it runs; qemu itself is bounded by `timeout` inside.
set_tests_properties(system.vm PROPERTIES FIXTURES_SETUP system_vm LABELS system TIMEOUT 900 PROCESSORS 2)

set(check ${CMAKE_CURRENT_SOURCE_DIR}/check-scenario.sh)
foreach(s guest_finished can v4l2 gpio kinect)
  add_test(NAME system.${s} COMMAND ${check} ${out} ${s})
  set_tests_properties(system.${s} PROPERTIES FIXTURES_REQUIRED system_vm LABELS system TIMEOUT 60)
endforeach()

find_program(SQPOSE_NODE node)
foreach(s daemon_can daemon_kinect)
  add_test(NAME system.${s}
    COMMAND ${check} ${out} ${s} -- ${SQPOSE_NODE} ${CMAKE_CURRENT_SOURCE_DIR}/host/check_daemon.cjs
            ${s} ${out} ${PROJECT_SOURCE_DIR}/docs/sqpose.dbc ${PROJECT_SOURCE_DIR}/.cache/node/node_modules/candied)
  set_tests_properties(system.${s} PROPERTIES FIXTURES_REQUIRED system_vm LABELS system TIMEOUT 60)
endforeach()
