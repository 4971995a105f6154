# SPDX-License-Identifier: BSD-3-Clause
# CPack: one Debian package of everything the build installs (the daemon sqposed, its
# systemd unit and default configuration, the tools sqpose and sqpose-can), for the
# architecture being built (arm64 from the aarch64 preset, armhf, or the host's).
#   cmake --build --preset aarch64 && (cd build/aarch64 && cpack -G DEB)
# The test package.deb_contents builds the package and checks its file list (dpkg-deb -c).
# The simulated board, sqposed-sim, is a host and developer tool: not installed, not here.
set(CPACK_GENERATOR DEB)
set(CPACK_PACKAGE_NAME sqpose)
set(CPACK_PACKAGE_VENDOR "sqpose")
set(CPACK_PACKAGE_CONTACT "sqpose maintainers <sqpose@localhost>")
set(CPACK_PACKAGE_DESCRIPTION_SUMMARY
    "Superquadric shape and pose of objects for a wheelchair-mounted arm (daemon and tools)")
set(CPACK_PACKAGING_INSTALL_PREFIX /usr)
set(CPACK_STRIP_FILES ON)
set(CPACK_DEBIAN_FILE_NAME DEB-DEFAULT)   # sqpose_<version>_<arch>.deb

if(CMAKE_SYSTEM_PROCESSOR MATCHES "^(aarch64|arm64)$")
  set(CPACK_DEBIAN_PACKAGE_ARCHITECTURE arm64)
elseif(CMAKE_SYSTEM_PROCESSOR MATCHES "^arm")
  set(CPACK_DEBIAN_PACKAGE_ARCHITECTURE armhf)
elseif(CMAKE_SYSTEM_PROCESSOR MATCHES "^(x86_64|AMD64)$")
  set(CPACK_DEBIAN_PACKAGE_ARCHITECTURE amd64)
endif()
# The shared libraries the executables link (readelf -d NEEDED), as Debian 12 packages.
# Written out rather than dpkg-shlibdeps, which cannot resolve cross-built binaries here.
set(CPACK_DEBIAN_PACKAGE_DEPENDS
    "libc6 (>= 2.36), libstdc++6 (>= 12), libgcc-s1, libpng16-16, liblzf1, zlib1g, libusb-1.0-0, libgpiod2, libinih1, libsystemd0")
set(CPACK_DEBIAN_PACKAGE_SECTION misc)
# The configuration is the administrator's once installed: a conffile, kept on upgrade.
set(CPACK_DEBIAN_PACKAGE_CONTROL_STRICT_PERMISSION ON)
set(_sqpose_conffiles "${PROJECT_BINARY_DIR}/debian/conffiles")
file(WRITE "${_sqpose_conffiles}" "/etc/sqpose/sqposed.conf\n")
set(CPACK_DEBIAN_PACKAGE_CONTROL_EXTRA "${_sqpose_conffiles}")
include(CPack)

if(SQPOSE_BUILD_TESTS AND NOT CMAKE_INSTALL_PREFIX STREQUAL "/usr")
  # /etc/sqpose comes from GNUInstallDirs' FULL_SYSCONFDIR, which is /etc only for /usr.
  add_test(NAME package.deb_contents COMMAND sh -c
    "echo 'SKIPPED: the .deb is checked in builds with CMAKE_INSTALL_PREFIX=/usr (the aarch64/armhf presets), this one has ${CMAKE_INSTALL_PREFIX}'; exit 77")
  set_tests_properties(package.deb_contents PROPERTIES SKIP_RETURN_CODE 77)
elseif(SQPOSE_BUILD_TESTS)
  add_test(NAME package.deb_contents
    COMMAND ${CMAKE_COMMAND}
      -DBINARY_DIR=${PROJECT_BINARY_DIR}
      -DARCH=${CPACK_DEBIAN_PACKAGE_ARCHITECTURE}
      -DVERSION=${PROJECT_VERSION}
      -DNM=${CMAKE_NM}
      -P ${PROJECT_SOURCE_DIR}/cmake/check_deb.cmake)
  set_tests_properties(package.deb_contents PROPERTIES TIMEOUT 300 RUN_SERIAL TRUE)
endif()
