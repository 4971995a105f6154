// SPDX-License-Identifier: BSD-3-Clause
// The commands of the `sqpose` tool. Output: exactly one JSON object on `out` on success
// (exit 0); one line on `err` and a non-zero exit on failure (2: usage, 1: input).
#pragma once

#include <iosfwd>

namespace sqpose::cli {

int run(int argc, const char* const* argv, std::ostream& out, std::ostream& err);

}  // namespace sqpose::cli
