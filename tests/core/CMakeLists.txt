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
  LIBS sqpose::core)

# Allocation counting: its own executable, since it replaces the global allocator.
sqpose_add_test(sqpose_core_alloc_tests
  SOURCES alloc_test.cpp
  LIBS sqpose::core sqpose_alloc_counter)
add_subdirectory(scene)
