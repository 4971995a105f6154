# SPDX-License-Identifier: BSD-3-Clause
# sqpose::io: PCD / PLY point-cloud readers and writers, depth PNG / PGM readers, PNG writer for the host tools (may allocate).
# binary_compressed PCD uses Debian's liblzf (package liblzf-dev).
find_package(liblzf CONFIG QUIET)
if(NOT TARGET liblzf::liblzf)
  # No CMake config: find the header and library directly.
  find_path(SQPOSE_LZF_INCLUDE_DIR lzf.h PATH_SUFFIXES liblzf REQUIRED)
  find_library(SQPOSE_LZF_LIBRARY lzf REQUIRED)
  add_library(liblzf::liblzf UNKNOWN IMPORTED GLOBAL)
  set_target_properties(liblzf::liblzf PROPERTIES
    IMPORTED_LOCATION "${SQPOSE_LZF_LIBRARY}"
    INTERFACE_INCLUDE_DIRECTORIES "${SQPOSE_LZF_INCLUDE_DIR}")
endif()

# Depth PNGs and the scene picture use Debian's libpng (package libpng-dev).
find_package(PNG REQUIRED)

add_library(sqpose_io STATIC
  src/cloud_io.cpp
  src/io_util.cpp
  src/pcd.cpp
  src/ply.cpp
  src/image_io.cpp
)
add_library(sqpose::io ALIAS sqpose_io)
target_include_directories(sqpose_io PUBLIC ${CMAKE_CURRENT_SOURCE_DIR}/include)
target_link_libraries(sqpose_io PUBLIC sqpose::core PRIVATE liblzf::liblzf PNG::PNG)
sqpose_warnings(sqpose_io)
