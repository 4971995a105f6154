# SPDX-License-Identifier: BSD-3-Clause
# sqpose::protocol: the CAN protocol to the arm controller (docs/can-protocol.md). Same
# rules as the rest of core/: no OS headers, no I/O, no exceptions, no allocation.
add_library(sqpose_protocol STATIC src/arm_protocol.cpp)
add_library(sqpose::protocol ALIAS sqpose_protocol)
target_include_directories(sqpose_protocol PUBLIC ${CMAKE_CURRENT_SOURCE_DIR}/include)
target_link_libraries(sqpose_protocol PUBLIC sqpose::core)
target_compile_options(sqpose_protocol PRIVATE -fno-exceptions -fno-rtti)
sqpose_warnings(sqpose_protocol)
