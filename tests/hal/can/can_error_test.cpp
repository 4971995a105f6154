// SPDX-License-Identifier: BSD-3-Clause
// The error-frame rule shared by every CanLink: fault-confinement transitions.
#include <gtest/gtest.h>

#include "sqpose/hal/can_error.hpp"

namespace sqpose::hal {
namespace {

using namespace can_error;

std::array<std::uint8_t, 8> crtl(std::uint8_t bits) {
  std::array<std::uint8_t, 8> d{};
  d[1] = bits;
  return d;
}
std::array<std::uint8_t, 8> counters(std::uint8_t tx, std::uint8_t rx) {
  std::array<std::uint8_t, 8> d{};
  d[6] = tx;
  d[7] = rx;
  return d;
}

TEST(CanError, ControllerBitsSetWarningAndPassive) {
  EXPECT_EQ(apply(LinkState::error_active, kCrtl, crtl(kCrtlRxWarning)).state,
            LinkState::error_warning);
  EXPECT_EQ(apply(LinkState::error_warning, kCrtl, crtl(kCrtlTxPassive)).state,
            LinkState::error_passive);
  // Passive wins when a frame reports both.
  EXPECT_EQ(apply(LinkState::error_active, kCrtl, crtl(kCrtlTxWarning | kCrtlRxPassive)).state,
            LinkState::error_passive);
  EXPECT_EQ(apply(LinkState::error_passive, kCrtl, crtl(kCrtlActive)).state,
            LinkState::error_active);
}

TEST(CanError, OverflowOnlyLeavesTheStateAlone) {
  EXPECT_EQ(apply(LinkState::error_warning, kCrtl, crtl(kCrtlRxOverflow)).state,
            LinkState::error_warning);
}

TEST(CanError, CountersGiveTheStateWhenNoControllerBits) {
  EXPECT_EQ(apply(LinkState::error_active, kCnt, counters(95, 0)).state, LinkState::error_active);
  EXPECT_EQ(apply(LinkState::error_active, kCnt, counters(96, 0)).state, LinkState::error_warning);
  EXPECT_EQ(apply(LinkState::error_active, kCnt, counters(0, 128)).state, LinkState::error_passive);
  EXPECT_EQ(apply(LinkState::error_passive, kCnt, counters(10, 3)).state, LinkState::error_active);
  EXPECT_EQ(apply(LinkState::error_active, kCrtl | kCnt, counters(130, 0)).state,
            LinkState::error_passive);
}

TEST(CanError, BusOffIsLeftOnlyByRestart) {
  const auto off = apply(LinkState::error_passive, kBusOff, {});
  EXPECT_EQ(off.state, LinkState::bus_off);
  EXPECT_TRUE(off.entered_bus_off);
  EXPECT_FALSE(apply(LinkState::bus_off, kBusOff, {}).entered_bus_off);  // counted once
  EXPECT_EQ(apply(LinkState::bus_off, kCrtl, crtl(kCrtlActive)).state, LinkState::bus_off);
  EXPECT_EQ(apply(LinkState::bus_off, kCnt, counters(0, 0)).state, LinkState::bus_off);
  EXPECT_EQ(apply(LinkState::bus_off, kRestarted, {}).state, LinkState::error_active);
  EXPECT_EQ(apply(LinkState::bus_off, kBusOff | kRestarted, {}).state, LinkState::bus_off);
}

TEST(CanError, NoAckIsReportedWithoutStateChange) {
  const auto e = apply(LinkState::error_active, kAck, {});
  EXPECT_TRUE(e.no_ack);
  EXPECT_EQ(e.state, LinkState::error_active);
  EXPECT_EQ(apply(LinkState::error_active, kTxTimeout, {}).state, LinkState::error_active);
}

TEST(CanError, DownIsSticky) {
  EXPECT_EQ(apply(LinkState::down, kRestarted, {}).state, LinkState::down);
}

}  // namespace
}  // namespace sqpose::hal
