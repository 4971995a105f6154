# SPDX-License-Identifier: BSD-3-Clause
# Host-side code: file readers/writers, the Kinect-like renderer, the `sqpose` CLI.
# These may allocate; core/ may not.
add_subdirectory(io)
add_subdirectory(synth)
add_subdirectory(replay)
add_subdirectory(cli)
