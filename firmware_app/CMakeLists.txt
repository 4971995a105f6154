# SPDX-License-Identifier: BSD-3-Clause
# sqposed, the perception daemon (see firmware_app/README.md): the loop and its pieces as a
# library (tests and the simulated board, sim/, link it), the executable, its systemd unit
# and example configuration. sqposed links the real backends only: no mock, no renderer.
find_package(PkgConfig REQUIRED)
pkg_check_modules(INIH REQUIRED IMPORTED_TARGET inih)
pkg_check_modules(SYSTEMD REQUIRED IMPORTED_TARGET libsystemd)

add_library(sqpose_app STATIC
  src/config.cpp src/log.cpp src/model_store.cpp src/signals.cpp src/watchdog.cpp src/daemon.cpp)
add_library(sqpose::app ALIAS sqpose_app)
target_include_directories(sqpose_app PUBLIC ${CMAKE_CURRENT_SOURCE_DIR}/include)
target_link_libraries(sqpose_app PUBLIC sqpose::protocol sqpose::scene sqpose::hal
  PRIVATE PkgConfig::INIH PkgConfig::SYSTEMD)
sqpose_warnings(sqpose_app)
# The daemon's parts (daemon.hpp): requests, camera, transmit side, the frame analysis.
target_sources(sqpose_app PRIVATE src/request_tracker.cpp src/camera_supervisor.cpp src/result_publisher.cpp
  src/daemon_analysis.cpp)

add_executable(sqposed src/main.cpp)
target_link_libraries(sqposed PRIVATE sqpose::app sqpose::hal_socketcan sqpose::hal_kinect
  sqpose::hal_depth_replay sqpose::hal_v4l2 sqpose::board_gpiod)
target_compile_definitions(sqposed PRIVATE SQPOSE_VERSION="${PROJECT_VERSION}")
sqpose_warnings(sqposed)
set_target_properties(sqposed PROPERTIES RUNTIME_OUTPUT_DIRECTORY ${PROJECT_BINARY_DIR})

include(GNUInstallDirs)
install(TARGETS sqposed RUNTIME DESTINATION ${CMAKE_INSTALL_SBINDIR})
install(FILES systemd/sqposed.service DESTINATION lib/systemd/system)
# FULL: /etc with the /usr prefix (the relative SYSCONFDIR would give /usr/etc).
install(FILES sqposed.conf DESTINATION ${CMAKE_INSTALL_FULL_SYSCONFDIR}/sqpose)

# sqpose-can: the bring-up tool (speaks the protocol as the arm would).
add_library(sqpose_can_tool STATIC can_tool/can_tool.cpp)
target_include_directories(sqpose_can_tool PUBLIC ${CMAKE_CURRENT_SOURCE_DIR}/can_tool)
target_link_libraries(sqpose_can_tool PUBLIC sqpose::protocol sqpose::hal)
sqpose_warnings(sqpose_can_tool)
add_executable(sqpose-can can_tool/main.cpp)
target_link_libraries(sqpose-can PRIVATE sqpose_can_tool sqpose::hal_socketcan)
sqpose_warnings(sqpose-can)
set_target_properties(sqpose-can PROPERTIES RUNTIME_OUTPUT_DIRECTORY ${PROJECT_BINARY_DIR})
install(TARGETS sqpose-can RUNTIME DESTINATION ${CMAKE_INSTALL_BINDIR})
