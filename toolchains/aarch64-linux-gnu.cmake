# SPDX-License-Identifier: BSD-3-Clause
# sqpose cross toolchain: 64-bit ARM (the onboard computer), Debian's g++-aarch64-linux-gnu,
# target libraries from Debian multiarch (arm64) or SQPOSE_SYSROOT, tests under qemu-aarch64.
# Options and the reasons behind them: linux-gnu-common.cmake. Presets: aarch64.
set(SQPOSE_CROSS_TRIPLE aarch64-linux-gnu)
set(SQPOSE_CROSS_PROCESSOR aarch64)
set(SQPOSE_CROSS_QEMU qemu-aarch64)
include(${CMAKE_CURRENT_LIST_DIR}/linux-gnu-common.cmake)
