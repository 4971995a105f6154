// SPDX-License-Identifier: BSD-3-Clause
#include "sqpose/board/board_description.hpp"

#include <gtest/gtest.h>

#include "sqpose/hal/capacity.hpp"

namespace sqpose::board {
namespace {

TEST(BoardDescription, ReferenceBoardIsValidAndNamesItsLines) {
  const BoardDescription& b = reference_board();
  EXPECT_TRUE(validate(b).ok());
  EXPECT_EQ(find_line(b, "SQ_ESTOP"), 2);
  EXPECT_EQ(find_line(b, "SQ_NOPE"), -1);
  EXPECT_STREQ(b.can_interface, "can0");
}

TEST(BoardDescription, BadDescriptionsAreRefused) {
  const LineSpec dup[] = {{"A", LineDirection::output}, {"A", LineDirection::input}};
  EXPECT_EQ(validate({"x", "x", dup, "can0", "", nullptr}).code(), Errc::invalid_argument);
  const LineSpec nameless[] = {{"", LineDirection::output}};
  EXPECT_EQ(validate({"x", "x", nameless, "can0", "", nullptr}).code(), Errc::invalid_argument);
  const LineSpec edgy_output[] = {{"A", LineDirection::output, false, Bias::as_is, false, EdgeDetect::both}};
  EXPECT_EQ(validate({"x", "x", edgy_output, "can0", "", nullptr}).code(), Errc::invalid_argument);
  LineSpec many[hal::capacity::kMaxGpioLines + 1];
  for (auto& l : many) l = {"same", LineDirection::input};
  EXPECT_EQ(validate({"x", "x", many, "can0", "", nullptr}).code(), Errc::invalid_argument);
}

}  // namespace
}  // namespace sqpose::board
