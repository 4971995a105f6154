// SPDX-License-Identifier: BSD-3-Clause
// The CanLink contract, one typed suite run against every implementation that runs on any
// Linux host: SocketCanLink over an AF_UNIX SOCK_SEQPACKET socketpair carrying struct
// can_frame (no AF_CAN needed; vcan is the VM system tests'), and the in-memory MockCanBus. Each harness gives
// the test a "peer": it injects raw frames as a driver would deliver them (flags, raw
// DLC, error frames), reads what the link sent, fills the TX queue and pulls the plug.
#include <fcntl.h>
#include <linux/can.h>
#include <sys/socket.h>
#include <unistd.h>

#include <cstring>
#include <optional>

#include <gtest/gtest.h>

#include "sqpose/hal/can_error.hpp"
#include "sqpose/hal/mock_can_bus.hpp"
#include "sqpose/hal/socketcan_link.hpp"

namespace sqpose::hal {
namespace {

CanFrame frame(std::uint16_t id, std::uint8_t dlc, std::uint8_t first = 0) {
  CanFrame f;
  f.id = id;
  f.dlc = dlc;
  for (std::uint8_t i = 0; i < 8; ++i) f.data[i] = static_cast<std::uint8_t>(first + i);
  return f;
}

class SocketCanHarness {
 public:
  SocketCanHarness() {
    int sv[2];
    EXPECT_EQ(::socketpair(AF_UNIX, SOCK_SEQPACKET | SOCK_CLOEXEC, 0, sv), 0);
    peer_.reset(sv[1]);
    ::fcntl(peer_.get(), F_SETFL, O_NONBLOCK);
    EXPECT_TRUE(link_.adopt(UniqueFd(sv[0])).ok());
  }
  CanLink& link() { return link_; }
  void inject(const RawCanFrame& raw) {
    can_frame cf{};
    cf.can_id = raw.can_id;
    cf.len = raw.len;
    std::memcpy(cf.data, raw.data.data(), 8);
    ASSERT_EQ(::send(peer_.get(), &cf, sizeof cf, MSG_NOSIGNAL), static_cast<ssize_t>(sizeof cf));
  }
  std::optional<RawCanFrame> sent() {
    can_frame cf{};
    if (::recv(peer_.get(), &cf, sizeof cf, MSG_DONTWAIT) != static_cast<ssize_t>(sizeof cf)) {
      return std::nullopt;
    }
    RawCanFrame raw;
    raw.can_id = cf.can_id;
    raw.len = cf.len;
    std::memcpy(raw.data.data(), cf.data, 8);
    return raw;
  }
  void fill_tx() {
    // The socketpair's buffer fills like a CAN TX queue: keep sending until refused.
    for (int i = 0; i < 1'000'000; ++i) {
      if (link_.send(frame(0x100, 8), 0).code() == Errc::busy) return;
    }
    FAIL() << "TX queue never filled";
  }
  void drain_tx() {
    while (sent()) {
    }
  }
  void unplug() { peer_.reset(); }

 private:
  SocketCanLink link_;
  UniqueFd peer_;
};

class MockHarness {
 public:
  CanLink& link() { return bus_.a(); }
  void inject(const RawCanFrame& raw) { bus_.a().inject(raw); }
  std::optional<RawCanFrame> sent() {
    // The peer end receives what `a` sent; hand it back in raw form.
    auto r = bus_.b().receive(0);
    if (!r) return std::nullopt;
    RawCanFrame raw;
    raw.can_id = r->id;
    raw.len = r->dlc;
    raw.data = r->data;
    return raw;
  }
  void fill_tx() { bus_.a().set_tx_full(true); }
  void drain_tx() { bus_.a().set_tx_full(false); }
  void unplug() { bus_.unplug(); }

 private:
  MockCanBus bus_;
};

template <typename H>
class CanLinkContract : public ::testing::Test {
 protected:
  H h;
};
using Implementations = ::testing::Types<SocketCanHarness, MockHarness>;
class Names {
 public:
  template <typename T>
  static std::string GetName(int) {
    return std::is_same_v<T, SocketCanHarness> ? "SocketCanOverSocketpair" : "MockBus";
  }
};
TYPED_TEST_SUITE(CanLinkContract, Implementations, Names);

RawCanFrame raw(std::uint32_t can_id, std::uint8_t len, std::uint8_t first = 0) {
  RawCanFrame r;
  r.can_id = can_id;
  r.len = len;
  for (std::uint8_t i = 0; i < 8; ++i) r.data[i] = static_cast<std::uint8_t>(first + i);
  return r;
}

TYPED_TEST(CanLinkContract, StartsErrorActiveWithZeroCounters) {
  EXPECT_EQ(this->h.link().state(), LinkState::error_active);
  const CanStats s = this->h.link().stats();
  EXPECT_EQ(s.rx_frames + s.tx_frames + s.rx_rejected + s.error_frames, 0u);
}

TYPED_TEST(CanLinkContract, SentFrameReachesThePeerUnchanged) {
  const CanFrame f = frame(0x688, 8, 0xA0);
  ASSERT_TRUE(this->h.link().send(f, 0).ok());
  auto got = this->h.sent();
  ASSERT_TRUE(got.has_value());
  EXPECT_EQ(got->can_id, 0x688u);  // no flag bits: an 11-bit data frame
  EXPECT_EQ(got->len, 8);
  EXPECT_EQ(0, std::memcmp(got->data.data(), f.data.data(), 8));
  EXPECT_EQ(this->h.link().stats().tx_frames, 1u);
}

TYPED_TEST(CanLinkContract, ShortFramesKeepTheirLength) {
  ASSERT_TRUE(this->h.link().send(frame(0x730, 1, 5), 0).ok());
  auto got = this->h.sent();
  ASSERT_TRUE(got.has_value());
  EXPECT_EQ(got->len, 1);
  EXPECT_EQ(got->data[0], 5);
}

TYPED_TEST(CanLinkContract, InvalidFramesAreRefusedAndNothingIsSent) {
  CanFrame too_long = frame(0x100, 8);
  too_long.dlc = 9;
  CanFrame extended = frame(0x800, 8);
  EXPECT_EQ(this->h.link().send(too_long, 0).code(), Errc::invalid_argument);
  EXPECT_EQ(this->h.link().send(extended, 0).code(), Errc::invalid_argument);
  EXPECT_FALSE(this->h.sent().has_value());
  EXPECT_EQ(this->h.link().stats().tx_frames, 0u);
}

TYPED_TEST(CanLinkContract, ReceivesFramesInOrder) {
  for (std::uint8_t i = 0; i < 5; ++i) this->h.inject(raw(0x680u + i, 8, i));
  for (std::uint8_t i = 0; i < 5; ++i) {
    auto r = this->h.link().receive(100);
    ASSERT_TRUE(r.has_value()) << to_string(r.error().code);
    EXPECT_EQ(r->id, 0x680 + i);
    EXPECT_EQ(r->dlc, 8);
    EXPECT_EQ(r->data[0], i);
  }
  EXPECT_EQ(this->h.link().stats().rx_frames, 5u);
}

TYPED_TEST(CanLinkContract, EmptyQueueTimesOut) {
  EXPECT_EQ(this->h.link().receive(0).error().code, Errc::timeout);
  EXPECT_EQ(this->h.link().receive(10).error().code, Errc::timeout);
}

TYPED_TEST(CanLinkContract, GarbageFramesAreCountedAndSkipped) {
  this->h.inject(raw(0x680, 9));                            // DLC 9 on a classic link
  this->h.inject(raw(0x680, 15));                           // DLC 15
  this->h.inject(raw(0x680 | RawCanFrame::kEffFlag, 8));    // 29-bit identifier
  this->h.inject(raw(0x680 | RawCanFrame::kRtrFlag, 0));    // remote frame
  this->h.inject(raw(0x1234, 8));                           // id bits beyond 11 without EFF
  this->h.inject(raw(0x681, 8, 42));                        // the one good frame
  auto r = this->h.link().receive(100);
  ASSERT_TRUE(r.has_value());
  EXPECT_EQ(r->id, 0x681);
  EXPECT_EQ(r->data[0], 42);
  EXPECT_EQ(this->h.link().stats().rx_rejected, 5u);
  EXPECT_EQ(this->h.link().receive(0).error().code, Errc::timeout);
}

TYPED_TEST(CanLinkContract, FiltersSelectFrames) {
  const CanFilter pm{0x680, 0x7F8};  // 0x680..0x687, the perception module's block
  ASSERT_TRUE(this->h.link().set_filters(std::span(&pm, 1)).ok());
  this->h.inject(raw(0x688, 8));
  this->h.inject(raw(0x67F, 8));
  this->h.inject(raw(0x687, 8));
  this->h.inject(raw(0x680, 8));
  auto a = this->h.link().receive(100);
  auto b = this->h.link().receive(100);
  ASSERT_TRUE(a.has_value());
  ASSERT_TRUE(b.has_value());
  EXPECT_EQ(a->id, 0x687);
  EXPECT_EQ(b->id, 0x680);
  EXPECT_EQ(this->h.link().receive(0).error().code, Errc::timeout);
  EXPECT_EQ(this->h.link().stats().rx_filtered, 2u);
}

TYPED_TEST(CanLinkContract, EmptyFilterListReceivesNothing) {
  ASSERT_TRUE(this->h.link().set_filters({}).ok());
  this->h.inject(raw(0x680, 8));
  EXPECT_EQ(this->h.link().receive(0).error().code, Errc::timeout);
}

TYPED_TEST(CanLinkContract, TooManyFiltersAreRefusedAndOldOnesKept) {
  const CanFilter one{0x680, 0x7FF};
  ASSERT_TRUE(this->h.link().set_filters(std::span(&one, 1)).ok());
  CanFilter many[capacity::kMaxCanFilters + 1] = {};
  EXPECT_EQ(this->h.link().set_filters(many).code(), Errc::capacity_exceeded);
  this->h.inject(raw(0x680, 8));
  this->h.inject(raw(0x000, 8));  // would pass the refused all-zero filters
  EXPECT_TRUE(this->h.link().receive(100).has_value());
  EXPECT_EQ(this->h.link().receive(0).error().code, Errc::timeout);
}

TYPED_TEST(CanLinkContract, ErrorFramesDriveTheLinkState) {
  auto err = [&](std::uint32_t classes, std::uint8_t d1 = 0) {
    RawCanFrame r = raw(RawCanFrame::kErrFlag | classes, 8);
    r.data = {};
    r.data[1] = d1;
    this->h.inject(r);
  };
  err(can_error::kCrtl, can_error::kCrtlTxWarning);
  EXPECT_EQ(this->h.link().receive(0).error().code, Errc::timeout);  // error frames are not data
  EXPECT_EQ(this->h.link().state(), LinkState::error_warning);
  err(can_error::kCrtl, can_error::kCrtlRxPassive);
  (void)this->h.link().receive(0);
  EXPECT_EQ(this->h.link().state(), LinkState::error_passive);
  err(can_error::kBusOff);
  (void)this->h.link().receive(0);
  EXPECT_EQ(this->h.link().state(), LinkState::bus_off);
  err(can_error::kCrtl, can_error::kCrtlActive);  // only a restart leaves bus-off
  (void)this->h.link().receive(0);
  EXPECT_EQ(this->h.link().state(), LinkState::bus_off);
  err(can_error::kRestarted);
  (void)this->h.link().receive(0);
  EXPECT_EQ(this->h.link().state(), LinkState::error_active);
  err(can_error::kAck);
  (void)this->h.link().receive(0);
  const CanStats s = this->h.link().stats();
  EXPECT_EQ(s.error_frames, 6u);
  EXPECT_EQ(s.bus_off_events, 1u);
  EXPECT_EQ(s.no_ack, 1u);
  EXPECT_EQ(s.rx_frames, 0u);
}

TYPED_TEST(CanLinkContract, DataAfterErrorFramesStillArrives) {
  RawCanFrame e = raw(RawCanFrame::kErrFlag | can_error::kBusOff, 8);
  this->h.inject(e);
  this->h.inject(raw(0x681, 8, 9));
  auto r = this->h.link().receive(100);
  ASSERT_TRUE(r.has_value());
  EXPECT_EQ(r->data[0], 9);
  EXPECT_EQ(this->h.link().state(), LinkState::bus_off);
}

TYPED_TEST(CanLinkContract, FullTxQueueIsBusyThenRecovers) {
  this->h.fill_tx();
  const auto before = this->h.link().stats().tx_queue_full;
  EXPECT_EQ(this->h.link().send(frame(0x688, 8), 0).code(), Errc::busy);
  EXPECT_EQ(this->h.link().send(frame(0x688, 8), 5).code(), Errc::busy);
  EXPECT_EQ(this->h.link().stats().tx_queue_full, before + 2);
  this->h.drain_tx();
  EXPECT_TRUE(this->h.link().send(frame(0x688, 8), 0).ok());
}

TYPED_TEST(CanLinkContract, UnplugIsReportedAsNoDevice) {
  this->h.unplug();
  EXPECT_EQ(this->h.link().receive(10).error().code, Errc::no_device);
  EXPECT_EQ(this->h.link().state(), LinkState::down);
  EXPECT_EQ(this->h.link().send(frame(0x688, 8), 0).code(), Errc::no_device);
}

}  // namespace
}  // namespace sqpose::hal
