// SPDX-License-Identifier: BSD-3-Clause
// What the tests run on. ctest sets SQPOSE_EMULATED=1 for the cross builds' tests, which
// run under qemu-user (the fits there are about 70 times slower than on the host): the
// heaviest tests then run a smaller set and print that they did. The host suite always
// runs them whole.
#pragma once

#include <cstdlib>

namespace sqpose::test {

inline bool emulated() {
  const char* e = std::getenv("SQPOSE_EMULATED");
  return e != nullptr && *e != '\0' && *e != '0';
}

}  // namespace sqpose::test
