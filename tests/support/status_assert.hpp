// SPDX-License-Identifier: BSD-3-Clause
// gtest helpers for the one error model (Status / Result<T>): a failed check shows the
// error's one-line message, e.g. ASSERT_TRUE(is_ok(io::write_pcd(p, c))) or
// ASSERT_TRUE(r) << text(r.error()).
#pragma once

#include <gtest/gtest.h>

#include <string>

#include "sqpose/core/status.hpp"

namespace sqpose::test {

/// The error's one-line message ("context: detail", see sqpose::message) as a string.
inline std::string text(const Error& e) { return std::string(message(e).view()); }

/// Success, or a failure that shows the error's message.
inline ::testing::AssertionResult is_ok(const Status& s) {
  if (s.ok()) return ::testing::AssertionSuccess();
  return ::testing::AssertionFailure() << text(s.error());
}

}  // namespace sqpose::test
