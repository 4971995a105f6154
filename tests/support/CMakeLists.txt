# SPDX-License-Identifier: BSD-3-Clause
# Test support: the allocation counter (replaces global operator new/delete and malloc).
add_library(sqpose_alloc_counter STATIC alloc_counter.cpp)
target_include_directories(sqpose_alloc_counter PUBLIC ${CMAKE_CURRENT_SOURCE_DIR})
sqpose_warnings(sqpose_alloc_counter)

# What the tests run on (test_env.hpp: SQPOSE_EMULATED, set by ctest for cross builds).
add_library(sqpose_test_env INTERFACE)
target_include_directories(sqpose_test_env INTERFACE ${CMAKE_CURRENT_SOURCE_DIR})

# Helpers shared across test folders, header-only and on every test's include path
# (through sqpose_test_env):
#   status_assert.hpp  gtest checks that show an error's message (is_ok, text)
#   test_clouds.hpp    small deterministic clouds on a superquadric (core only)
#   scene_frames.hpp   rendered table frames (the scene, daemon and `sqpose scene` tests):
#                      link sqpose_test_scene_frames, which brings the renderer and scene
add_library(sqpose_test_scene_frames INTERFACE)
target_link_libraries(sqpose_test_scene_frames INTERFACE sqpose_test_env sqpose::scene sqpose::synth)
