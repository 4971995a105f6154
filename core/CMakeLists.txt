# SPDX-License-Identifier: BSD-3-Clause
# sqpose::core: pure computation over Eigen and the standard library. No OS headers, no
# I/O, no threads, no allocation after set-up, no exceptions.
add_library(sqpose_core STATIC
  src/voxel_grid.cpp
  src/order_statistics.cpp
  src/pca.cpp
  src/fit/kernels.cpp
  src/fit/multiscale.cpp
  src/support_plane.cpp
  src/silhouette.cpp
)
add_library(sqpose::core ALIAS sqpose_core)
target_include_directories(sqpose_core PUBLIC ${CMAKE_CURRENT_SOURCE_DIR}/include)
target_link_libraries(sqpose_core PUBLIC Eigen3::Eigen)
target_compile_options(sqpose_core PRIVATE -fno-exceptions -fno-rtti)
sqpose_warnings(sqpose_core)
# The per-point kernels: -O3 so they vectorise (see cmake/SqposeOptions.cmake).
set_source_files_properties(src/fit/kernels.cpp
  src/fit/multiscale.cpp src/voxel_grid.cpp src/pca.cpp src/order_statistics.cpp src/silhouette.cpp
  PROPERTIES
  COMPILE_OPTIONS "-O3;${SQPOSE_KERNEL_FLAGS}")
add_subdirectory(scene)
add_subdirectory(protocol)
