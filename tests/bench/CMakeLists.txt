# SPDX-License-Identifier: BSD-3-Clause
# Benchmarks (Google Benchmark). They print our figure, the baseline's and the ratio in
# one run; tests never assert timing.
find_package(benchmark REQUIRED)
add_executable(sqpose_fit_benchmark fit_benchmark.cpp)
target_link_libraries(sqpose_fit_benchmark PRIVATE sqpose::core sqpose::synth benchmark::benchmark)
sqpose_warnings(sqpose_fit_benchmark)

add_executable(sqpose_scene_benchmark scene_benchmark.cpp)
target_link_libraries(sqpose_scene_benchmark PRIVATE sqpose::scene sqpose::synth sqpose::io benchmark::benchmark)
target_compile_definitions(sqpose_scene_benchmark PRIVATE SQPOSE_SHARED_DATA="${SQPOSE_SHARED_DATA}")
sqpose_warnings(sqpose_scene_benchmark)

add_executable(sqpose_daemon_benchmark daemon_benchmark.cpp)
target_link_libraries(sqpose_daemon_benchmark PRIVATE sqpose::sim benchmark::benchmark)
sqpose_warnings(sqpose_daemon_benchmark)

add_executable(sqpose_accuracy_benchmark accuracy_benchmark.cpp)
target_link_libraries(sqpose_accuracy_benchmark PRIVATE sqpose::core sqpose::synth)
sqpose_warnings(sqpose_accuracy_benchmark)
