// SPDX-License-Identifier: BSD-3-Clause
// A scratch file for the fuzz targets whose code under test reads or writes paths.
#pragma once

#include <stdlib.h>
#include <unistd.h>

#include <cstdlib>
#include <string>

#include "fuzz_check.hpp"

namespace sqpose::fuzz {

/// A file name in a private directory (under /dev/shm when it exists: no disk I/O per input).
inline const std::string& scratch_file(const char* name) {
  static const std::string dir = [] {
    std::string tmpl = (access("/dev/shm", W_OK) == 0 ? std::string("/dev/shm") : std::string("/tmp")) +
                       "/sqpose-fuzz-XXXXXX";
    FUZZ_CHECK(mkdtemp(tmpl.data()) != nullptr);
    std::string d = tmpl;
    // Removed at exit (the files in it are removed after every use).
    static std::string remove_at_exit = d;
    std::atexit([] { ::rmdir(remove_at_exit.c_str()); });
    return d;
  }();
  static std::string path;
  path = dir + "/" + name;
  return path;
}

}  // namespace sqpose::fuzz
