# SPDX-License-Identifier: BSD-3-Clause
# Fuzz targets for every parser and decoder (docs/reliability.md). Each target is one
# source file defining LLVMFuzzerTestOneInput, built two ways:
#  - always (every preset, g++ included): fuzz_replay_NAME, a gtest that runs the target
#    over its committed seed corpus (corpus/NAME) and every input that once crashed it
#    (regressions/NAME), so the invariants and the fixed crashes run in the normal suite;
#  - with SQPOSE_FUZZ=ON (preset `fuzz`: clang, -fsanitize=fuzzer,address,undefined):
#    fuzz_NAME, the libFuzzer executable that scripts/fuzz runs.
option(SQPOSE_FUZZ "Build the libFuzzer executables (needs clang; preset fuzz)" OFF)

set(SQPOSE_FUZZ_TARGETS)
# sqpose_fuzz_target(NAME SOURCES... LIBS ...)
function(sqpose_fuzz_target name)
  cmake_parse_arguments(F "" "" "SOURCES;LIBS" ${ARGN})
  # The replay test: the same target code driven by gtest over the committed inputs.
  sqpose_add_test(fuzz_replay_${name} SOURCES ${F_SOURCES} replay_main.cpp LIBS ${F_LIBS})
  target_include_directories(fuzz_replay_${name} PRIVATE ${CMAKE_CURRENT_SOURCE_DIR})
  target_compile_definitions(fuzz_replay_${name} PRIVATE
    SQPOSE_FUZZ_NAME="${name}"
    SQPOSE_FUZZ_SUITE=FuzzReplay_${name}
    SQPOSE_FUZZ_DIR="${CMAKE_CURRENT_SOURCE_DIR}")
  if(SQPOSE_FUZZ)
    add_executable(fuzz_${name} ${F_SOURCES})
    target_include_directories(fuzz_${name} PRIVATE ${CMAKE_CURRENT_SOURCE_DIR})
    target_link_libraries(fuzz_${name} PRIVATE ${F_LIBS})
    target_link_options(fuzz_${name} PRIVATE -fsanitize=fuzzer)
    target_compile_definitions(fuzz_${name} PRIVATE SQPOSE_FUZZING=1)
    sqpose_warnings(fuzz_${name})
    set_target_properties(fuzz_${name} PROPERTIES RUNTIME_OUTPUT_DIRECTORY ${PROJECT_BINARY_DIR}/fuzz)
    set(SQPOSE_FUZZ_TARGETS ${SQPOSE_FUZZ_TARGETS} fuzz_${name} PARENT_SCOPE)
  endif()
endfunction()

# The private headers of tools/io (detail::parse_pcd / parse_ply take bytes, no file).
set(SQPOSE_IO_SRC ${PROJECT_SOURCE_DIR}/tools/io/src)

sqpose_fuzz_target(pcd SOURCES pcd_fuzz.cpp LIBS sqpose::io)
target_include_directories(fuzz_replay_pcd PRIVATE ${SQPOSE_IO_SRC})
sqpose_fuzz_target(ply SOURCES ply_fuzz.cpp LIBS sqpose::io)
target_include_directories(fuzz_replay_ply PRIVATE ${SQPOSE_IO_SRC})
if(SQPOSE_FUZZ)
  target_include_directories(fuzz_pcd PRIVATE ${SQPOSE_IO_SRC})
  target_include_directories(fuzz_ply PRIVATE ${SQPOSE_IO_SRC})
endif()
sqpose_fuzz_target(depth_image SOURCES depth_image_fuzz.cpp LIBS sqpose::replay sqpose::io)
sqpose_fuzz_target(can_codec SOURCES can_codec_fuzz.cpp LIBS sqpose::protocol)
sqpose_fuzz_target(kinect SOURCES kinect_fuzz.cpp LIBS sqpose::hal_kinect_model)
sqpose_fuzz_target(v4l2_camera SOURCES v4l2_camera_fuzz.cpp LIBS sqpose::hal_v4l2)
sqpose_fuzz_target(config SOURCES config_fuzz.cpp LIBS sqpose::app)
sqpose_fuzz_target(model_store SOURCES model_store_fuzz.cpp LIBS sqpose::app)
# The daemon's request state machine on the mock HAL (the simulated board's pieces).
sqpose_fuzz_target(daemon SOURCES daemon_fuzz.cpp LIBS sqpose::sim)

if(SQPOSE_FUZZ)
  add_custom_target(fuzz_all DEPENDS ${SQPOSE_FUZZ_TARGETS})
endif()
