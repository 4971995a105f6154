# SPDX-License-Identifier: BSD-3-Clause
add_subdirectory(can)
add_subdirectory(depth)
add_subdirectory(camera)
