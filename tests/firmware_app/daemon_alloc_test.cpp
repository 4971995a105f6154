// SPDX-License-Identifier: BSD-3-Clause
// Proves the zero for the request / track loop: after start-up (and one warm-up request),
// LOCATE, TRACK for a second, CANCEL, garbage frames, a controller loss and its return,
// an e-stop and its release allocate nothing — the daemon, the simulated arm and the
// simulated depth source together.
#include <gtest/gtest.h>

#include "alloc_counter.hpp"
#include "sqpose/app/sim_board.hpp"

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
  protocol::Frame junk;
  junk.id = b.config().ids.base;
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
  const std::int64_t n = scope.count();
  EXPECT_GE(b.arm().results().size(), 20u) << "the loop did real work";
  EXPECT_EQ(n, 0) << (test::counts_malloc() ? "" : "(operator new only: sanitizer build)");
}

}  // namespace
}  // namespace sqpose::app::sim
