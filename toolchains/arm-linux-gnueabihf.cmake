# SPDX-License-Identifier: BSD-3-Clause
# sqpose cross toolchain: 32-bit ARM hard-float (armv7-a, Debian armhf), Debian's
# g++-arm-linux-gnueabihf, target libraries from Debian multiarch (armhf) or SQPOSE_SYSROOT,
# tests under qemu-arm. Options and the reasons behind them: linux-gnu-common.cmake.
# Presets: armhf.
set(SQPOSE_CROSS_TRIPLE arm-linux-gnueabihf)
set(SQPOSE_CROSS_PROCESSOR arm)
set(SQPOSE_CROSS_QEMU qemu-arm)
include(${CMAKE_CURRENT_LIST_DIR}/linux-gnu-common.cmake)
