# SPDX-License-Identifier: BSD-3-Clause
# Shared part of the sqpose cross toolchain files (aarch64-linux-gnu.cmake,
# arm-linux-gnueabihf.cmake): include()d by them after they set SQPOSE_CROSS_TRIPLE,
# SQPOSE_CROSS_PROCESSOR and SQPOSE_CROSS_QEMU. Nothing here names one machine's paths.
#
# Cache variables (set with -D or in a preset):
#   SQPOSE_SYSROOT   empty (default): Debian multiarch on the build machine, the target's
#                    -dev packages installed as <pkg>:arm64 / <pkg>:armhf (scripts/setup-cross),
#                    libraries in /usr/lib/<triple>. Otherwise a target root file system
#                    (e.g. debootstrap'ed or copied from the board): used as CMAKE_SYSROOT,
#                    for pkg-config and as qemu's -L prefix.
#   SQPOSE_CROSS_EMULATOR  the command ctest runs target programs with
#                    (CMAKE_CROSSCOMPILING_EMULATOR); default "<qemu> -L <root>", where
#                    <root> is SQPOSE_SYSROOT or "/". Empty: no emulator (ctest cannot run).
#   SQPOSE_CROSS_COMPILER_PREFIX  default "<triple>-" (Debian's cross g++ names).
#
# Why "-L /" and not "-L /usr/<triple>": the cross compiler's own libc6-<arch>-cross
# (2.36-8cross1) is older than the multiarch libc6:<arch> (2.36-9+deb12uN) that libusb,
# libgpiod... pull in; mixing the two ld.so/libc makes pthread_create spin for ever under
# qemu. With "-L /" the guest's loader and every library come from one multiarch set.

set(CMAKE_SYSTEM_NAME Linux)
set(CMAKE_SYSTEM_PROCESSOR ${SQPOSE_CROSS_PROCESSOR})

set(SQPOSE_CROSS_COMPILER_PREFIX "${SQPOSE_CROSS_TRIPLE}-" CACHE STRING
    "Prefix of the cross compiler's programs (gcc, g++)")
set(SQPOSE_SYSROOT "" CACHE PATH
    "Target root file system; empty: Debian multiarch packages on this machine")

set(CMAKE_C_COMPILER ${SQPOSE_CROSS_COMPILER_PREFIX}gcc)
set(CMAKE_CXX_COMPILER ${SQPOSE_CROSS_COMPILER_PREFIX}g++)
set(CMAKE_LIBRARY_ARCHITECTURE ${SQPOSE_CROSS_TRIPLE})

if(SQPOSE_SYSROOT)
  set(CMAKE_SYSROOT "${SQPOSE_SYSROOT}")
  set(CMAKE_FIND_ROOT_PATH "${SQPOSE_SYSROOT}")
  set(CMAKE_FIND_ROOT_PATH_MODE_LIBRARY ONLY)
  set(CMAKE_FIND_ROOT_PATH_MODE_INCLUDE ONLY)
  set(CMAKE_FIND_ROOT_PATH_MODE_PACKAGE ONLY)
  set(ENV{PKG_CONFIG_SYSROOT_DIR} "${SQPOSE_SYSROOT}")
  set(ENV{PKG_CONFIG_LIBDIR}
      "${SQPOSE_SYSROOT}/usr/lib/${SQPOSE_CROSS_TRIPLE}/pkgconfig:${SQPOSE_SYSROOT}/usr/share/pkgconfig")
  set(_sqpose_emulator_root "${SQPOSE_SYSROOT}")
else()
  # Multiarch: headers in /usr/include (shared), libraries and .pc files per triple.
  # CMAKE_LIBRARY_ARCHITECTURE makes find_library/find_package look in /usr/lib/<triple>;
  # pkg-config must see only the target's .pc files, never the host's.
  set(ENV{PKG_CONFIG_SYSROOT_DIR} "")
  set(ENV{PKG_CONFIG_LIBDIR} "/usr/lib/${SQPOSE_CROSS_TRIPLE}/pkgconfig:/usr/share/pkgconfig")
  set(_sqpose_emulator_root "/")
endif()
set(ENV{PKG_CONFIG_PATH} "")
# Programs (qemu, node, sh) always come from the build machine.
set(CMAKE_FIND_ROOT_PATH_MODE_PROGRAM NEVER)

set(SQPOSE_CROSS_EMULATOR "${SQPOSE_CROSS_QEMU};-L;${_sqpose_emulator_root}" CACHE STRING
    "Command (a ;-list) that runs target programs on this machine; empty for none")
if(SQPOSE_CROSS_EMULATOR)
  set(CMAKE_CROSSCOMPILING_EMULATOR "${SQPOSE_CROSS_EMULATOR}")
endif()
