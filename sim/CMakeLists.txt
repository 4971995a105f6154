# SPDX-License-Identifier: BSD-3-Clause
# The simulated board (see sim/README.md): the daemon on the mock HAL and simulated time,
# with a rendered Kinect-like scene, a mock camera, mock GPIO and a simulated arm on an
# in-memory CAN bus; the soak; and sqposed-sim, the executable that runs them. A host and
# developer tool: not installed, not packaged (the .deb check asserts it).
add_library(sqpose_sim STATIC src/sim_board.cpp src/soak.cpp)
add_library(sqpose::sim ALIAS sqpose_sim)
target_include_directories(sqpose_sim PUBLIC ${CMAKE_CURRENT_SOURCE_DIR}/include)
target_link_libraries(sqpose_sim PUBLIC sqpose::app sqpose::hal_can_mock sqpose::board_gpio_mock
  sqpose::hal_kinect_model sqpose::hal_camera_mock sqpose::synth)
sqpose_warnings(sqpose_sim)

add_executable(sqposed-sim src/main.cpp src/one_request.cpp)
target_link_libraries(sqposed-sim PRIVATE sqpose::sim)
target_compile_definitions(sqposed-sim PRIVATE SQPOSE_VERSION="${PROJECT_VERSION}")
sqpose_warnings(sqposed-sim)
set_target_properties(sqposed-sim PROPERTIES RUNTIME_OUTPUT_DIRECTORY ${PROJECT_BINARY_DIR})
