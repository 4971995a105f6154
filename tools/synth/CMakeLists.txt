# SPDX-License-Identifier: BSD-3-Clause
# sqpose::synth: the Kinect-v1-like renderer of superquadrics on a table, synthetic object
# samples with ground truth, and fit-accuracy metrics (sqpose::eval). Host-only.
add_library(sqpose_synth STATIC
  src/kinect.cpp
  src/sample.cpp
  src/metrics.cpp
  src/table_scene.cpp
)
add_library(sqpose::synth ALIAS sqpose_synth)
target_include_directories(sqpose_synth PUBLIC ${CMAKE_CURRENT_SOURCE_DIR}/include)
target_link_libraries(sqpose_synth PUBLIC sqpose::core)
# Tests render many frames: optimise even in Debug builds.
target_compile_options(sqpose_synth PRIVATE $<$<CONFIG:Debug>:-O2>)
# metrics.cpp: the accuracy tests' IoU samples 48^3 cells a comparison, a loop of
# arithmetic on values (it indexes no buffer; the file's other functions copy a few
# medians' inputs into vectors): uninstrumented in the sanitizer build, where the
# instrumentation made the IoU a third of the scene evaluation's time.
if(SQPOSE_SANITIZE)
  set_source_files_properties(src/metrics.cpp PROPERTIES COMPILE_OPTIONS "-fno-sanitize=all")
endif()
sqpose_warnings(sqpose_synth)
