// SPDX-License-Identifier: BSD-3-Clause
// Proves the zero for the request / track loop: after start-up (and one warm-up request),
// LOCATE, TRACK for a second, CANCEL, garbage frames, a controller loss and its return,
// an e-stop and its release, the camera streaming, unplugged (fault, retries) and
// replugged allocate nothing — the daemon, the simulated arm, the simulated depth source
// and the mock camera together. A second run does it on a slow board (the loop serviced
// between analysis stages, requests acked mid-analysis), with depth packet loss through
// the Kinect reassembler, a bus-off and its restart, and a flood of garbage frames.
#include <gtest/gtest.h>

#include "alloc_counter.hpp"
#include "sqpose/sim/sim_board.hpp"
#include "sqpose/hal/can_error.hpp"

namespace sqpose::app::sim {
namespace {

using protocol::Command;

TEST(DaemonAllocation, TheRequestAndTrackLoopAllocatesNothing) {
  SimBoard b;  // quiet: the daemon's log lines are formatted on the stack and dropped
  ASSERT_TRUE(b.start().ok());
  b.run_for(250);
  b.arm().request(Command::locate);
  ASSERT_TRUE(b.run_until([&] { return !b.arm().results().empty(); }, 500));
  b.arm().clear();

  test::AllocationScope scope;
  b.arm().request(Command::locate, protocol::FrameSel::robot_base);
  ASSERT_TRUE(b.run_until([&] { return b.arm().results().size() == 1; }, 500));
  b.arm().request(Command::track);
  b.run_for(1000);
  b.arm().request(Command::cancel);
  CanFrame junk;
  junk.id = b.config().ids.base;
  junk.dlc = protocol::kDlc;
  b.arm().send_raw(junk);  // bad CRC
  b.run_for(50);
  b.arm().set_alive(false);
  b.run_for(500);
  b.arm().set_alive(true);
  b.run_for(200);
  ASSERT_TRUE(b.gpio().schedule("SQ_ESTOP", true, b.clock().now_ns() + 5'000'000).ok());
  b.arm().request(Command::track);
  b.run_for(100);
  ASSERT_TRUE(b.gpio().schedule("SQ_ESTOP", false, b.clock().now_ns() + 5'000'000).ok());
  b.run_for(100);
  b.camera()->unplug();
  b.run_for(500);
  b.camera()->replug();
  b.run_for(400);
  const std::int64_t n = scope.count();
  EXPECT_GE(b.arm().results().size(), 20u) << "the loop did real work";
  EXPECT_GE(b.daemon().stats().camera_frames, 40u);
  EXPECT_EQ(b.daemon().stats().camera_faults, 1u);
  EXPECT_FALSE(b.daemon().faults() & protocol::fault::camera) << "recovered";
  EXPECT_EQ(n, 0) << (test::counts_malloc() ? "" : "(operator new only: sanitizer build)");
}

void flood(void* ctx, hal::MonoNs /*now*/) {
  auto* b = static_cast<SimBoard*>(ctx);
  hal::RawCanFrame f;
  f.can_id = b->config().ids.base;  // a request with a bad CRC
  f.len = 8;
  f.data = {0x00, 0x01, 0x07, 0x01, 0, 0, 0, 0};
  b->bus().a().inject(f);
  f.can_id = 0x123;  // outside the block: filtered
  b->bus().a().inject(f);
}

TEST(DaemonAllocation, ASlowBoardWithFaultsAllocatesNothing) {
  SimOptions o;
  o.stage_cost_ms = {4, 12, 8, 6, 1};
  SimBoard b(o);
  ASSERT_TRUE(b.start().ok());
  b.run_for(250);
  b.arm().request(Command::locate);
  ASSERT_TRUE(b.run_until([&] { return !b.arm().results().empty(); }, 500));
  b.depth().set_packet_loss(0.01);
  b.run_for(100);  // the packet path warmed up
  b.depth().set_packet_loss(0);
  b.arm().clear();

  test::AllocationScope scope;
  b.arm().request(Command::track);
  // Eight frames tracked (a tick here may hold a whole analysis: the stage costs move the
  // clock 43 ms inside it, so a count of ticks is no fixed time).
  const std::uint64_t analysed = b.daemon().stats().frames_analysed;
  ASSERT_TRUE(b.run_until([&] { return b.daemon().stats().frames_analysed >= analysed + 8; }, 500));
  // BUSY, acked mid-analysis: three requests, due 3, 16 and 29 ms ahead of the clock, so
  // that they fall at different points of the analyses that TRACK keeps running.
  for (int k = 0; k < 3; ++k) {
    b.arm().request_at(b.clock().now_ns() + (3 + 13 * k) * hal::kNsPerMs, Command::locate);
    b.run_for(5);
  }
  b.arm().request(Command::cancel);
  b.run_for(20);
  b.depth().set_packet_loss(0.01);  // through the Kinect reassembler
  b.arm().request(Command::locate);
  b.run_for(2);
  b.run_until([&] { return !b.daemon().request_running(); }, 400);
  b.depth().set_packet_loss(0);
  b.set_background(&flood, &b);
  b.run_for(100);
  b.arm().request(Command::locate);
  b.run_for(100);
  b.set_background(nullptr, nullptr);
  hal::RawCanFrame off;
  off.can_id = hal::RawCanFrame::kErrFlag | hal::can_error::kBusOff;
  off.len = 8;
  b.bus().a().inject(off);
  b.run_for(200);
  hal::RawCanFrame restarted = off;
  restarted.can_id = hal::RawCanFrame::kErrFlag | hal::can_error::kRestarted;
  b.bus().a().inject(restarted);
  b.run_for(50);
  b.arm().request(Command::locate);
  b.run_for(100);
  const std::int64_t n = scope.count();
  EXPECT_GE(b.arm().results().size(), 4u) << "the loop did real work";
  EXPECT_GE(b.requests_during_analysis(), 3u) << "the three BUSY requests came mid-analysis";
  EXPECT_GT(b.depth().stats().packets_lost, 0u);
  EXPECT_GT(b.daemon().rx_stats().bad_crc, 100u);
  EXPECT_EQ(n, 0) << (test::counts_malloc() ? "" : "(operator new only: sanitizer build)");
}

}  // namespace
}  // namespace sqpose::app::sim
