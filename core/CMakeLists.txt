# SPDX-License-Identifier: BSD-3-Clause
# sqpose::core: pure computation over Eigen and the standard library. No OS headers, no
# I/O, no threads, no allocation after set-up, no exceptions.
set(SQPOSE_CORE_FIT_SOURCES  # the superquadric fits (core/src/fit/)
  src/fit/kernels.cpp
  src/fit/silhouette_term.cpp
  src/fit/normalised_cloud.cpp
  src/fit/starts.cpp
  src/fit/objective.cpp
  src/fit/candidate_set.cpp
  src/fit/classic.cpp
  src/fit/multiscale.cpp
)
add_library(sqpose_core STATIC
  src/voxel_grid.cpp
  src/order_statistics.cpp
  src/pca.cpp
  ${SQPOSE_CORE_FIT_SOURCES}
  src/support_plane.cpp
  src/silhouette.cpp
)
add_library(sqpose::core ALIAS sqpose_core)
target_include_directories(sqpose_core PUBLIC ${CMAKE_CURRENT_SOURCE_DIR}/include)
target_link_libraries(sqpose_core PUBLIC Eigen3::Eigen)
target_compile_options(sqpose_core PRIVATE -fno-exceptions -fno-rtti)
sqpose_warnings(sqpose_core)
# The per-point kernels: -O3 so they vectorise (see cmake/SqposeOptions.cmake). Every file
# of the fits has them, as the kernels' callers and the LM solver did in one file.
set_source_files_properties(${SQPOSE_CORE_FIT_SOURCES} src/voxel_grid.cpp src/pca.cpp src/order_statistics.cpp
  src/silhouette.cpp
  PROPERTIES
  COMPILE_OPTIONS "-O3;${SQPOSE_KERNEL_FLAGS}")
add_subdirectory(scene)
add_subdirectory(protocol)
