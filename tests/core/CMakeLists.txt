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
# fit_kernel_test.cpp checks the kernels through core's internal header (fit/internal.hpp).
target_include_directories(sqpose_core_tests PRIVATE ${PROJECT_SOURCE_DIR}/core/src)

# Allocation counting: its own executable, since it replaces the global allocator.
sqpose_add_test(sqpose_core_alloc_tests
  SOURCES alloc_test.cpp
  LIBS sqpose::core sqpose_alloc_counter)
# The AVX2 clones of the per-point kernels are vectorised (check_vectorised.sh reads the
# machine code). Only x86-64 g++ builds make the clones
# (core/include/sqpose/core/detail/kernel_clones.hpp); the sanitizer and debug builds have
# none or build them at other levels, so there the check compiles the kernels' files once
# more with the release build's flags, into a library nothing links.
if(CMAKE_SYSTEM_PROCESSOR MATCHES "^(x86_64|AMD64)$" AND CMAKE_CXX_COMPILER_ID STREQUAL "GNU"
   AND NOT CMAKE_CROSSCOMPILING AND CMAKE_OBJDUMP)
  if(SQPOSE_SANITIZE OR NOT CMAKE_BUILD_TYPE STREQUAL "Release")
    add_library(sqpose_vectorisation_probe STATIC
      ${PROJECT_SOURCE_DIR}/core/src/fit/kernels.cpp
      ${PROJECT_SOURCE_DIR}/core/src/fit/normalised_cloud.cpp
      ${PROJECT_SOURCE_DIR}/core/src/silhouette.cpp
      ${PROJECT_SOURCE_DIR}/core/src/voxel_grid.cpp
      ${PROJECT_SOURCE_DIR}/core/src/pca.cpp
      ${PROJECT_SOURCE_DIR}/core/scene/src/depth_to_points.cpp
      ${PROJECT_SOURCE_DIR}/core/scene/src/table_plane.cpp)
    target_include_directories(sqpose_vectorisation_probe PRIVATE
      ${PROJECT_SOURCE_DIR}/core/include ${PROJECT_SOURCE_DIR}/core/src ${PROJECT_SOURCE_DIR}/core/scene/include)
    target_link_libraries(sqpose_vectorisation_probe PRIVATE Eigen3::Eigen)
    # Not the directory's options (the sanitizers): exactly the release build's.
    set_property(TARGET sqpose_vectorisation_probe PROPERTY COMPILE_OPTIONS
      -O3 -DNDEBUG -fno-exceptions -fno-rtti ${SQPOSE_KERNEL_FLAGS})
    set(SQPOSE_CLONE_LIBS $<TARGET_FILE:sqpose_vectorisation_probe>)
  else()
    set(SQPOSE_CLONE_LIBS $<TARGET_FILE:sqpose_core> $<TARGET_FILE:sqpose_scene>)
  endif()
  add_test(NAME build.kernel_clones_are_vectorised
           COMMAND sh ${CMAKE_CURRENT_SOURCE_DIR}/check_vectorised.sh ${CMAKE_OBJDUMP} ${SQPOSE_CLONE_LIBS})
endif()

add_subdirectory(scene)
add_subdirectory(protocol)
