// SPDX-License-Identifier: BSD-3-Clause
// SocketCanLink against the kernel's CAN stack (can, can-raw, vcan) in the system-test
// guest: the paths the host's socketpair cannot reach. Kernel CAN_RAW_FILTER (frames that
// do not match never reach user space), 29-bit and RTR frames kept out by the kernel
// filter, error frames from the bus turning into link states, SO_RXQ_OVFL counting real
// receive-queue drops, a real ENOBUFS from a full TX queue (a pfifo qdisc of length 0 on
// vcan0) retried until the deadline and then reported busy, or sent once the queue
// drains, and the interface going down and away. Needs vcan0 up (the guest's init does
// it) and iproute2's tc in /usr/sbin (busybox's shell would run its own tc applet, which
// knows no pfifo, for a bare "tc").
#include <linux/can.h>
#include <linux/can/error.h>
#include <linux/can/raw.h>
#include <net/if.h>
#include <sys/socket.h>
#include <unistd.h>

#include <chrono>
#include <cstdlib>
#include <cstring>
#include <string>
#include <thread>

#include <gtest/gtest.h>

#include "sqpose/hal/socketcan_link.hpp"

namespace sqpose::hal {
namespace {

constexpr const char* kIf = "vcan0";

int sh(const std::string& cmd) { return std::system(cmd.c_str()); }

CanFrame frame(std::uint16_t id, std::uint8_t b0 = 0) {
  CanFrame f;
  f.id = id;
  f.dlc = 8;
  f.data = {b0, 1, 2, 3, 4, 5, 6, 7};
  return f;
}

// A raw PF_CAN socket that sends what the HAL would refuse to: error frames, 29-bit ids.
class RawPeer {
 public:
  explicit RawPeer(const char* ifname) {
    fd_ = ::socket(PF_CAN, SOCK_RAW, CAN_RAW);
    sockaddr_can a{};
    a.can_family = AF_CAN;
    a.can_ifindex = static_cast<int>(::if_nametoindex(ifname));
    ok_ = fd_ >= 0 && ::bind(fd_, reinterpret_cast<sockaddr*>(&a), sizeof a) == 0;
  }
  ~RawPeer() {
    if (fd_ >= 0) ::close(fd_);
  }
  bool ok() const { return ok_; }
  bool send(canid_t id, std::initializer_list<std::uint8_t> data) {
    can_frame cf{};
    cf.can_id = id;
    cf.len = static_cast<std::uint8_t>(data.size());
    std::copy(data.begin(), data.end(), cf.data);
    return ::write(fd_, &cf, sizeof cf) == static_cast<ssize_t>(sizeof cf);
  }

 private:
  int fd_ = -1;
  bool ok_ = false;
};

class VcanTest : public ::testing::Test {
 protected:
  void SetUp() override {
    ASSERT_NE(::if_nametoindex(kIf), 0u) << "vcan0 is missing: the guest's init creates it";
    ASSERT_TRUE(tx.open(kIf).ok());
    ASSERT_TRUE(rx.open(kIf).ok());
    EXPECT_EQ(rx.state(), LinkState::error_active);
  }
  SocketCanLink tx, rx;
};

TEST_F(VcanTest, FramesCrossTheKernelBusInOrder) {
  for (std::uint8_t i = 0; i < 20; ++i) ASSERT_TRUE(tx.send(frame(0x680 + (i % 8), i), 100).ok());
  for (std::uint8_t i = 0; i < 20; ++i) {
    auto f = rx.receive(1000);
    ASSERT_TRUE(f) << "frame " << int(i) << ": " << f.error().detail;
    EXPECT_EQ(*f, frame(0x680 + (i % 8), i));
  }
  EXPECT_EQ(rx.receive(50).error().code, Errc::timeout);
  EXPECT_EQ(tx.stats().tx_frames, 20u);
  EXPECT_EQ(rx.stats().rx_frames, 20u);
  // A socket does not receive its own frames (CAN_RAW_RECV_OWN_MSGS is off).
  EXPECT_EQ(tx.receive(0).error().code, Errc::timeout);
}

TEST_F(VcanTest, KernelFilterDropsFramesBeforeUserSpace) {
  const CanFilter pm{0x680, 0x7F8};  // what the daemon asks for: base + 0..7
  ASSERT_TRUE(rx.set_filters({&pm, 1}).ok());
  for (std::uint16_t id : {0x123, 0x681, 0x688, 0x687, 0x700, 0x680}) ASSERT_TRUE(tx.send(frame(id), 100).ok());
  std::vector<std::uint16_t> got;
  while (auto f = rx.receive(200)) got.push_back(f->id);
  EXPECT_EQ(got, (std::vector<std::uint16_t>{0x681, 0x687, 0x680}));
  // The kernel dropped the others: user space never saw (or counted) them.
  EXPECT_EQ(rx.stats().rx_filtered, 0u);
  EXPECT_EQ(rx.stats().rx_frames, 3u);

  // An empty list: no data frames at all.
  ASSERT_TRUE(rx.set_filters({}).ok());
  ASSERT_TRUE(tx.send(frame(0x681), 100).ok());
  EXPECT_EQ(rx.receive(200).error().code, Errc::timeout);
}

TEST_F(VcanTest, ExtendedAndRemoteFramesNeverArrive) {
  RawPeer peer(kIf);
  ASSERT_TRUE(peer.ok());
  const CanFilter pm{0x680, 0x7F8};
  ASSERT_TRUE(rx.set_filters({&pm, 1}).ok());
  ASSERT_TRUE(peer.send(0x681 | CAN_EFF_FLAG, {1, 2, 3}));  // 29-bit with a matching low part
  ASSERT_TRUE(peer.send(0x681 | CAN_RTR_FLAG, {}));
  ASSERT_TRUE(peer.send(0x682, {9}));
  auto f = rx.receive(1000);
  ASSERT_TRUE(f);
  EXPECT_EQ(f->id, 0x682);
  EXPECT_EQ(f->dlc, 1);
  EXPECT_EQ(rx.receive(200).error().code, Errc::timeout);
  // Without filters the kernel passes them and user space rejects and counts them.
  SocketCanLink all;
  ASSERT_TRUE(all.open(kIf).ok());
  ASSERT_TRUE(peer.send(0x12345 | CAN_EFF_FLAG, {1}));
  ASSERT_TRUE(peer.send(0x100 | CAN_RTR_FLAG, {}));
  ASSERT_TRUE(peer.send(0x101, {2}));
  f = all.receive(1000);
  ASSERT_TRUE(f);
  EXPECT_EQ(f->id, 0x101);
  EXPECT_EQ(all.stats().rx_rejected, 2u);
}

TEST_F(VcanTest, ErrorFramesFromTheBusDriveTheLinkState) {
  RawPeer peer(kIf);
  ASSERT_TRUE(peer.ok());
  // What a controller driver reports (linux/can/error.h), delivered by the kernel to the
  // error-frame subscription of the link.
  ASSERT_TRUE(peer.send(CAN_ERR_FLAG | CAN_ERR_CRTL, {0, CAN_ERR_CRTL_TX_WARNING, 0, 0, 0, 0, 100, 0}));
  EXPECT_EQ(rx.receive(300).error().code, Errc::timeout);  // error frames are not data
  EXPECT_EQ(rx.state(), LinkState::error_warning);
  ASSERT_TRUE(peer.send(CAN_ERR_FLAG | CAN_ERR_CRTL, {0, CAN_ERR_CRTL_TX_PASSIVE, 0, 0, 0, 0, 130, 0}));
  (void)rx.receive(300);
  EXPECT_EQ(rx.state(), LinkState::error_passive);
  ASSERT_TRUE(peer.send(CAN_ERR_FLAG | CAN_ERR_BUSOFF, {0, 0, 0, 0, 0, 0, 0, 0}));
  (void)rx.receive(300);
  EXPECT_EQ(rx.state(), LinkState::bus_off);
  ASSERT_TRUE(peer.send(CAN_ERR_FLAG | CAN_ERR_RESTARTED, {0, 0, 0, 0, 0, 0, 0, 0}));
  ASSERT_TRUE(peer.send(0x681, {5}));
  auto f = rx.receive(1000);
  ASSERT_TRUE(f);  // the data frame after the restart still arrives
  EXPECT_EQ(f->id, 0x681);
  EXPECT_EQ(rx.state(), LinkState::error_active);
  ASSERT_TRUE(peer.send(CAN_ERR_FLAG | CAN_ERR_ACK, {0, 0, 0, 0, 0, 0, 0, 0}));
  (void)rx.receive(300);
  const CanStats s = rx.stats();
  EXPECT_EQ(s.error_frames, 5u);
  EXPECT_EQ(s.bus_off_events, 1u);
  EXPECT_EQ(s.no_ack, 1u);
  // A protocol/bus error is not subscribed: the kernel does not deliver it.
  ASSERT_TRUE(peer.send(CAN_ERR_FLAG | CAN_ERR_PROT | CAN_ERR_BUSERROR, {0, 0, 0, 0, 0, 0, 0, 0}));
  (void)rx.receive(300);
  EXPECT_EQ(rx.stats().error_frames, 5u);
}

TEST_F(VcanTest, ReceiveQueueOverflowIsCountedFromTheKernel) {
  const int small = 1;  // the kernel rounds it up to its minimum (a few frames' worth)
  ASSERT_EQ(::setsockopt(rx.fd(), SOL_SOCKET, SO_RCVBUF, &small, sizeof small), 0);
  constexpr int kSent = 300;
  for (int i = 0; i < kSent; ++i) ASSERT_TRUE(tx.send(frame(0x681, static_cast<std::uint8_t>(i)), 100).ok());
  int got = 0;
  while (rx.receive(200)) ++got;
  EXPECT_LT(got, kSent) << "the queue should have overflowed";
  // The kernel stamps its drop counter on each queued frame: the frames queued before the
  // drops carry the old count, the next frame after them carries the new one.
  ASSERT_TRUE(tx.send(frame(0x682), 100).ok());
  auto last = rx.receive(1000);
  ASSERT_TRUE(last);
  EXPECT_EQ(last->id, 0x682);
  ++got;
  const CanStats s = rx.stats();
  EXPECT_GT(s.rx_overflow, 0u);
  // Every frame is either delivered or counted as dropped by the kernel.
  EXPECT_EQ(static_cast<std::uint64_t>(got) + s.rx_overflow, static_cast<std::uint64_t>(kSent + 1));
}

TEST_F(VcanTest, FullTxQueueIsEnobufsRetriedThenBusy) {
  // pfifo with limit 0: the qdisc drops every frame, can_send() returns ENOBUFS.
  ASSERT_EQ(sh("/usr/sbin/tc qdisc add dev vcan0 root pfifo limit 0"), 0);
  const Status s = tx.send(frame(0x688), 100);
  EXPECT_EQ(s.code(), Errc::busy);
  EXPECT_EQ(s.error().sys_errno, ENOBUFS);
  EXPECT_EQ(tx.stats().tx_queue_full, 1u);
  EXPECT_EQ(tx.stats().tx_frames, 0u);
  EXPECT_EQ(rx.receive(100).error().code, Errc::timeout);
  // The queue drains while send() is retrying: the frame goes out within its deadline.
  std::thread drain([] {
    std::this_thread::sleep_for(std::chrono::milliseconds(300));
    (void)sh("/usr/sbin/tc qdisc del dev vcan0 root");
  });
  const Status later = tx.send(frame(0x689), 20'000);
  drain.join();
  EXPECT_TRUE(later.ok()) << later.detail();
  auto f = rx.receive(1000);
  ASSERT_TRUE(f);
  EXPECT_EQ(f->id, 0x689);
  EXPECT_EQ(tx.stats().tx_queue_full, 1u);
}

TEST(VcanLifecycle, InterfaceDownThenRemoved) {
  ASSERT_EQ(sh("ip link add dev vcan9 type vcan && ip link set vcan9 up"), 0);
  SocketCanLink a, b;
  ASSERT_TRUE(a.open("vcan9").ok());
  ASSERT_TRUE(b.open("vcan9").ok());
  ASSERT_TRUE(a.send(frame(0x681), 100).ok());
  ASSERT_TRUE(b.receive(1000));
  ASSERT_EQ(sh("ip link set vcan9 down"), 0);
  const Status down = a.send(frame(0x681), 100);
  EXPECT_EQ(down.code(), Errc::unavailable) << down.detail();
  EXPECT_EQ(down.error().sys_errno, ENETDOWN);
  auto r = b.receive(200);  // the kernel reports ENETDOWN once to each bound socket
  ASSERT_FALSE(r);
  EXPECT_EQ(r.error().code, Errc::unavailable);
  ASSERT_EQ(sh("ip link set vcan9 up"), 0);
  ASSERT_TRUE(a.send(frame(0x682), 100).ok());
  r = b.receive(1000);
  ASSERT_TRUE(r);
  EXPECT_EQ(r->id, 0x682);
  ASSERT_EQ(sh("ip link del dev vcan9"), 0);
  r = b.receive(500);
  ASSERT_FALSE(r);
  EXPECT_EQ(r.error().code, Errc::no_device);
  EXPECT_EQ(b.state(), LinkState::down);
  EXPECT_EQ(b.send(frame(0x681), 0).code(), Errc::no_device);
  // Opening a missing interface fails cleanly.
  SocketCanLink c;
  EXPECT_EQ(c.open("vcan9").code(), Errc::not_found);
}

}  // namespace
}  // namespace sqpose::hal
