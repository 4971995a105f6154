# SPDX-License-Identifier: BSD-3-Clause
add_subdirectory(io)
add_subdirectory(synth)
add_subdirectory(replay)
add_subdirectory(cli)
