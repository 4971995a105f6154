# SPDX-License-Identifier: BSD-3-Clause
# sqpose::scene: depth frame -> support plane -> object clusters -> a fit per object.
# Same rules as the rest of core/: no OS headers, no I/O, no exceptions, no allocation
# after the SceneWorkspace is created.
add_library(sqpose_scene STATIC src/scene.cpp)
add_library(sqpose::scene ALIAS sqpose_scene)
target_include_directories(sqpose_scene PUBLIC ${CMAKE_CURRENT_SOURCE_DIR}/include)
target_link_libraries(sqpose_scene PUBLIC sqpose::core)
target_compile_options(sqpose_scene PRIVATE -fno-exceptions -fno-rtti
  $<$<CONFIG:Debug>:-O2> ${SQPOSE_KERNEL_FLAGS})
sqpose_warnings(sqpose_scene)
