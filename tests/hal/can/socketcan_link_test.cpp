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

#include <fcntl.h>
#include <poll.h>
#include <linux/can.h>
#include <unistd.h>

#include <thread>

namespace sqpose::hal {
namespace {

struct Pair {
  Pair() {
    int sv[2];
    EXPECT_EQ(::socketpair(AF_UNIX, SOCK_SEQPACKET | SOCK_CLOEXEC, 0, sv), 0);
    EXPECT_TRUE(link.adopt(UniqueFd(sv[0])).ok());
    peer.reset(sv[1]);
  }
  SocketCanLink link;
  UniqueFd peer;
};

TEST(SocketCanLink, ShortReadsAreRejectedNotMisread) {
  Pair p;
  const unsigned char half[8] = {0x80, 0x06, 0, 0, 8, 0, 0, 0};
  ASSERT_EQ(::send(p.peer.get(), half, sizeof half, 0), 8);
  can_frame good{};
  good.can_id = 0x123;
  good.len = 2;
  good.data[0] = 0xAB;
  ASSERT_EQ(::send(p.peer.get(), &good, sizeof good, 0), static_cast<ssize_t>(sizeof good));
  auto r = p.link.receive(100);
  ASSERT_TRUE(r.has_value());
  EXPECT_EQ(r->id, 0x123);
  EXPECT_EQ(r->data[0], 0xAB);
  EXPECT_EQ(p.link.stats().rx_rejected, 1u);
}

TEST(SocketCanLink, SendWaitsForRoomUntilItsDeadline) {
  Pair p;
  CanFrame f;
  f.id = 0x688;
  f.dlc = 8;
  int sent = 0;
  while (p.link.send(f, 0).ok()) ++sent;  // fill the queue
  ASSERT_GT(sent, 0);
  // A reader drains the peer while send() waits: the frame goes out before the deadline.
  std::thread reader([&] {
    can_frame cf{};
    for (int i = 0; i < sent + 1; ++i) {
      pollfd pfd{p.peer.get(), POLLIN, 0};
      ::poll(&pfd, 1, 10'000);
      (void)::recv(p.peer.get(), &cf, sizeof cf, 0);
    }
  });
  const Status s = p.link.send(f, 10'000);
  reader.join();
  EXPECT_TRUE(s.ok()) << to_string(s.code());
  EXPECT_EQ(p.link.stats().tx_frames, static_cast<std::uint64_t>(sent) + 1);
}

}  // namespace
}  // namespace sqpose::hal
