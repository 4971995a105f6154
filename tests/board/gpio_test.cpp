// SPDX-License-Identifier: BSD-3-Clause
// hal::Gpio behaviour on the scripted mock (the only implementation that can run here),
// and the libgpiod backend's clear failure on a machine without the board's lines.
#include <gtest/gtest.h>

#include "sqpose/board/gpiod_gpio.hpp"
#include "sqpose/board/mock_gpio.hpp"

namespace sqpose::board {
namespace {

class Gpio : public ::testing::Test {
 protected:
  void SetUp() override { ASSERT_TRUE(gpio.open(reference_board()).ok()); }
  hal::GpioLine line(const char* name) { return gpio.line(name).value(); }
  hal::ManualClock clock{1'000'000'000};
  MockGpio gpio{clock};
};

TEST_F(Gpio, LinesAreFoundByName) {
  EXPECT_EQ(line("SQ_STATUS_LED"), 0);
  EXPECT_EQ(line("SQ_CAPTURE_TRIG"), 3);
  EXPECT_EQ(gpio.line("SQ_NO_SUCH_LINE").error().code, Errc::not_found);
}

TEST_F(Gpio, OutputsStartAtTheirInitialLevelAndReadBack) {
  EXPECT_FALSE(gpio.get(line("SQ_STATUS_LED")).value());
  EXPECT_TRUE(gpio.get(line("SQ_SENSOR_PWR_EN")).value());
  ASSERT_TRUE(gpio.set(line("SQ_STATUS_LED"), true).ok());
  EXPECT_TRUE(gpio.get(line("SQ_STATUS_LED")).value());
  EXPECT_EQ(gpio.driven("SQ_STATUS_LED"), 1);
  EXPECT_EQ(gpio.writes("SQ_STATUS_LED"), 1u);
}

TEST_F(Gpio, InputsAndUnknownLinesCannotBeDriven) {
  EXPECT_EQ(gpio.set(line("SQ_ESTOP"), true).code(), Errc::invalid_argument);
  EXPECT_EQ(gpio.set(hal::GpioLine{200}, true).code(), Errc::invalid_argument);
  EXPECT_EQ(gpio.get(hal::GpioLine{200}).error().code, Errc::invalid_argument);
}

TEST_F(Gpio, NoEdgeIsATimeout) {
  EXPECT_EQ(gpio.wait_event(50).error().code, Errc::timeout);
}

TEST_F(Gpio, ScriptedEdgesArriveInOrderWithTheirTimes) {
  const hal::MonoNs t0 = clock.now_ns();
  ASSERT_TRUE(gpio.schedule("SQ_ESTOP", true, t0 + 5 * hal::kNsPerMs).ok());
  ASSERT_TRUE(gpio.schedule("SQ_ESTOP", false, t0 + 500 * hal::kNsPerMs).ok());
  auto a = gpio.wait_event(100);
  ASSERT_TRUE(a.has_value());
  EXPECT_EQ(a->line, line("SQ_ESTOP"));
  EXPECT_EQ(a->edge, hal::Edge::rising);
  EXPECT_TRUE(a->active);
  EXPECT_EQ(a->timestamp_ns, t0 + 5 * hal::kNsPerMs);
  EXPECT_TRUE(gpio.get(line("SQ_ESTOP")).value());
  EXPECT_EQ(gpio.wait_event(100).error().code, Errc::timeout);  // the fall is 500 ms out
  auto b = gpio.wait_event(1000);
  ASSERT_TRUE(b.has_value());
  EXPECT_EQ(b->edge, hal::Edge::falling);
  EXPECT_FALSE(gpio.get(line("SQ_ESTOP")).value());
}

TEST_F(Gpio, OnlyTheEdgesALineAsksForBecomeEvents) {
  const hal::MonoNs t0 = clock.now_ns();
  ASSERT_TRUE(gpio.schedule("SQ_CAPTURE_TRIG", true, t0 + 1 * hal::kNsPerMs).ok());
  ASSERT_TRUE(gpio.schedule("SQ_CAPTURE_TRIG", false, t0 + 2 * hal::kNsPerMs).ok());
  ASSERT_TRUE(gpio.schedule("SQ_CAPTURE_TRIG", true, t0 + 3 * hal::kNsPerMs).ok());
  auto a = gpio.wait_event(10);
  auto b = gpio.wait_event(10);
  ASSERT_TRUE(a.has_value() && b.has_value());
  EXPECT_EQ(a->edge, hal::Edge::rising);
  EXPECT_EQ(b->edge, hal::Edge::rising);  // the falling edge between changed the level only
  EXPECT_EQ(b->timestamp_ns, t0 + 3 * hal::kNsPerMs);
}

TEST_F(Gpio, ContactBounceIsDebounced) {
  const hal::MonoNs t0 = clock.now_ns();
  // The e-stop contact opens and bounces for 6 ms; SQ_ESTOP debounces 20 ms.
  for (int i = 0; i < 6; ++i) {
    ASSERT_TRUE(gpio.schedule("SQ_ESTOP", i % 2 == 0, t0 + (1 + i) * hal::kNsPerMs).ok());
  }
  ASSERT_TRUE(gpio.schedule("SQ_ESTOP", true, t0 + 8 * hal::kNsPerMs).ok());
  auto a = gpio.wait_event(100);
  ASSERT_TRUE(a.has_value());
  EXPECT_EQ(a->timestamp_ns, t0 + 1 * hal::kNsPerMs);
  EXPECT_EQ(gpio.wait_event(100).error().code, Errc::timeout);
  EXPECT_EQ(gpio.debounced(), 6u);
  EXPECT_TRUE(gpio.get(line("SQ_ESTOP")).value());  // the level is still right
}

TEST_F(Gpio, ScriptsOnlyDriveInputs) {
  EXPECT_EQ(gpio.schedule("SQ_STATUS_LED", true, 0).code(), Errc::invalid_argument);
  EXPECT_EQ(gpio.schedule("SQ_NOPE", true, 0).code(), Errc::invalid_argument);
}

TEST(GpiodGpio, MissingLineIsNotFoundAndNothingStaysRequested) {
  GpiodGpio gpio;
  EXPECT_EQ(gpio.line("SQ_STATUS_LED").error().code, Errc::unavailable);  // not open
  const Status s = gpio.open(reference_board());
  if (s.ok()) GTEST_SKIP() << "this machine has the reference board's GPIO lines";
  // This CI machine has no gpiochip at all: libgpiod finds no line by that name.
  EXPECT_EQ(s.code(), Errc::not_found) << to_string(s.code()) << " errno " << s.error().sys_errno;
  ASSERT_NE(gpio.missing_line(), nullptr);
  EXPECT_STREQ(gpio.missing_line(), "SQ_STATUS_LED");
  EXPECT_EQ(gpio.wait_event(0).error().code, Errc::unavailable);
  EXPECT_EQ(gpio.set(0, true).code(), Errc::invalid_argument);
}

}  // namespace
}  // namespace sqpose::board
