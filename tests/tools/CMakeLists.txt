# SPDX-License-Identifier: BSD-3-Clause
foreach(dir io synth cli)
  if(EXISTS ${CMAKE_CURRENT_SOURCE_DIR}/${dir}/CMakeLists.txt AND NOT dir IN_LIST SQPOSE_SKIP_DIRS)
    add_subdirectory(${dir})
  endif()
endforeach()
