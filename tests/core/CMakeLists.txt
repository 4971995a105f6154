# SPDX-License-Identifier: BSD-3-Clause
sqpose_add_test(sqpose_core_tests
  SOURCES
    status_test.cpp
    fast_math_test.cpp
    index_math_test.cpp
    levenberg_marquardt_test.cpp
    voxel_grid_test.cpp
    superquadric_test.cpp
    fit_test.cpp
    support_plane_test.cpp
    silhouette_test.cpp
    order_statistics_test.cpp
    fit_kernel_test.cpp
  LIBS sqpose::core)
# fit_kernel_test.cpp checks the kernels through core's internal header (fit_internal.hpp).
target_include_directories(sqpose_core_tests PRIVATE ${PROJECT_SOURCE_DIR}/core/src)

# Allocation counting: its own executable, since it replaces the global allocator.
sqpose_add_test(sqpose_core_alloc_tests
  SOURCES alloc_test.cpp
  LIBS sqpose::core sqpose_alloc_counter)
add_subdirectory(scene)
