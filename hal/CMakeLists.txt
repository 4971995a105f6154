# SPDX-License-Identifier: BSD-3-Clause
# The hardware abstraction layer: interfaces and value types (sqpose::hal, no Linux
# headers in its public headers), real backends and their mocks as siblings. Every
# backend is compiled on every build; see hal/README.md for what each is tested against.
find_package(PkgConfig REQUIRED)
pkg_check_modules(LIBUSB REQUIRED IMPORTED_TARGET libusb-1.0)

# sqpose_hal_library(NAME SOURCES... [LIBS ...]): one backend or mock, its headers in
# include/ beside its sources, no exceptions.
function(sqpose_hal_library name)
  cmake_parse_arguments(L "" "" "SOURCES;LIBS" ${ARGN})
  add_library(${name} STATIC ${L_SOURCES})
  target_include_directories(${name} PUBLIC ${CMAKE_CURRENT_SOURCE_DIR}/include)
  target_link_libraries(${name} PUBLIC ${L_LIBS})
  target_compile_options(${name} PRIVATE -fno-exceptions)
  sqpose_warnings(${name})
endfunction()

sqpose_hal_library(sqpose_hal
  SOURCES src/posix.cpp src/can_error.cpp src/depth_frame_ring.cpp src/playback_source.cpp
  LIBS sqpose::core)
add_library(sqpose::hal ALIAS sqpose_hal)

add_subdirectory(can/socketcan)
add_subdirectory(can/mock)
add_subdirectory(depth/kinect_model)
add_subdirectory(depth/kinect)
add_subdirectory(depth/replay)
add_subdirectory(depth/mock)
add_subdirectory(camera/v4l2)
add_subdirectory(camera/mock)
