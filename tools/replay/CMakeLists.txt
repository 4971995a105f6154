# SPDX-License-Identifier: BSD-3-Clause
# sqpose::replay: depth files (16-bit depth PNG, raw Kinect PGM, organised PCD) played as a
# hal::DepthSource, read through tools/io (libpng, liblzf). Used by tests and a fuzz
# target; the hal backends do not link it, nor does it link a backend (only the pure
# Kinect model, for the fallback table and the device clock).
add_library(sqpose_replay STATIC src/depth_file_replay_source.cpp)
add_library(sqpose::replay ALIAS sqpose_replay)
target_include_directories(sqpose_replay PUBLIC ${CMAKE_CURRENT_SOURCE_DIR}/include)
target_link_libraries(sqpose_replay PUBLIC sqpose::hal sqpose::hal_kinect_model sqpose::io)
target_compile_options(sqpose_replay PRIVATE -fno-exceptions)
sqpose_warnings(sqpose_replay)
