// SPDX-License-Identifier: BSD-3-Clause
// SocketCanLink specifics the contract suite cannot reach: opening a real CAN socket on
// this kernel, the SO_RXQ_OVFL control message (a socketpair cannot carry it, so the
// parser is fed a hand-built msghdr), and the drop counter's wrap-around.
#include <sys/socket.h>

#include <cstring>

#include <gtest/gtest.h>

#include "sqpose/hal/socketcan_link.hpp"

namespace sqpose::hal {
namespace {

TEST(SocketCanLink, OpenReportsWhyItCannot) {
  SocketCanLink link;
  EXPECT_EQ(link.open("").code(), Errc::invalid_argument);
  EXPECT_EQ(link.open("a-name-longer-than-ifnamsiz").code(), Errc::invalid_argument);
  const Status s = link.open("sqpose-nocan");
  // Without AF_CAN (this CI kernel) the socket cannot exist; with it, the interface does
  // not. Either way: a clear error, no crash, and the link stays down.
  EXPECT_TRUE(s.code() == Errc::unavailable || s.code() == Errc::not_found) << to_string(s.code());
  EXPECT_NE(s.error().sys_errno, 0);
  EXPECT_FALSE(link.is_open());
  EXPECT_EQ(link.state(), LinkState::down);
  EXPECT_EQ(link.receive(0).error().code, Errc::no_device);
}

TEST(SocketCanLink, AdoptRefusesAnInvalidDescriptor) {
  SocketCanLink link;
  EXPECT_EQ(link.adopt(UniqueFd()).code(), Errc::invalid_argument);
}

TEST(SocketCanLink, ParsesTheRxQueueOverflowCounter) {
  alignas(cmsghdr) unsigned char control[CMSG_SPACE(sizeof(std::uint32_t)) + CMSG_SPACE(sizeof(int))];
  std::memset(control, 0, sizeof control);
  msghdr msg{};
  msg.msg_control = control;
  msg.msg_controllen = sizeof control;
  // An unrelated control message first, then the counter.
  cmsghdr* c = CMSG_FIRSTHDR(&msg);
  c->cmsg_level = SOL_SOCKET;
  c->cmsg_type = SCM_RIGHTS;
  c->cmsg_len = CMSG_LEN(sizeof(int));
  c = CMSG_NXTHDR(&msg, c);
  ASSERT_NE(c, nullptr);
  c->cmsg_level = SOL_SOCKET;
  c->cmsg_type = SO_RXQ_OVFL;
  c->cmsg_len = CMSG_LEN(sizeof(std::uint32_t));
  const std::uint32_t counter = 1234;
  std::memcpy(CMSG_DATA(c), &counter, sizeof counter);
  auto got = SocketCanLink::rx_drop_counter(msg);
  ASSERT_TRUE(got.has_value());
  EXPECT_EQ(*got, 1234u);

  msghdr none{};
  EXPECT_FALSE(SocketCanLink::rx_drop_counter(none).has_value());
}

TEST(SocketCanLink, DropCounterIsCumulativeAndWraps) {
  SocketCanLink link;
  link.note_drop_counter(10);
  link.note_drop_counter(10);  // the kernel repeats the total on every frame
  link.note_drop_counter(15);
  EXPECT_EQ(link.stats().rx_overflow, 15u);
  link.note_drop_counter(0xFFFFFFF0u);
  link.note_drop_counter(0x00000005u);  // wrapped: 21 more
  EXPECT_EQ(link.stats().rx_overflow, std::uint64_t{0xFFFFFFF0u} + 21u);
}

}  // namespace
}  // namespace sqpose::hal
