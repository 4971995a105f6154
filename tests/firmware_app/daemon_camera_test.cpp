// SPDX-License-Identifier: BSD-3-Clause
// The camera and the ack during an analysis, on the simulated board and simulated time:
//  - the colour camera in the one loop: opened at start-up, frames dequeued and requeued,
//    the latest kept, sequence gaps counted, unplug -> camera fault in the status frame
//    (FaultFlags bit 5, DEGRADED) with retries backing off, replug -> recovered;
//  - the 20 ms ack while an analysis runs: with simulated stage costs (a slow board whose
//    analysis takes longer than the ack budget), requests sent at every phase of an
//    analysis are acknowledged within 20 ms, and a CANCEL mid-analysis sends nothing of it.
#include <gtest/gtest.h>

#include <algorithm>

#include "daemon_rig.hpp"
#include "sqpose/synth/metrics.hpp"

namespace sqpose::app::sim {
namespace {

TEST(DaemonCamera, FramesFlowTheLatestIsKeptAndGapsAreCounted) {
  auto b = ready_board();
  ASSERT_NE(b->camera(), nullptr);
  const DaemonStats s0 = b->daemon().stats();
  const std::uint64_t seen0 = b->camera()->stats().frames;
  std::uint64_t last_seq = 0;
  bool have = false;
  for (int i = 0; i < 1000; ++i) {
    b->tick();
    const hal::CameraFrame* f = b->daemon().latest_camera_frame();
    ASSERT_NE(f, nullptr);
    // The kept frame is never from the future, and never older than two periods (one
    // lost) + a tick.
    EXPECT_LE(f->timestamp_ns, b->clock().now_ns());
    EXPECT_GE(f->timestamp_ns, b->clock().now_ns() - 68 * kMs);
    if (have) {
      EXPECT_GE(f->sequence, last_seq);
    }
    last_seq = f->sequence;
    have = true;
  }
  const DaemonStats& s = b->daemon().stats();
  // 30 Hz for a second; one image in four of the loop is lost (sequence gap).
  const std::uint64_t got = s.camera_frames - s0.camera_frames;
  EXPECT_GE(got, 21u);
  EXPECT_LE(got, 24u);
  EXPECT_EQ(got, b->camera()->stats().frames - seen0) << "every frame the camera delivered was taken";
  // The camera counts a lost image when it skips it; the daemon when the next one arrives.
  EXPECT_LE(s.camera_dropped, b->camera()->stats().dropped);
  EXPECT_GE(s.camera_dropped + 1, b->camera()->stats().dropped);
  EXPECT_GE(s.camera_dropped - s0.camera_dropped, 7u);
  EXPECT_FALSE(b->daemon().faults() & protocol::fault::camera);
  EXPECT_EQ(b->daemon().module_state(), ModuleState::ready);
  EXPECT_EQ(s.camera_faults, 0u);
}

TEST(DaemonCamera, UnplugIsReportedRetriedWithBackOffAndReplugRecovers) {
  SimOptions o;
  o.keep_logs = true;
  auto b = ready_board(o);
  b->camera()->unplug();
  const hal::MonoNs t_unplug = b->clock().now_ns();
  // Retries back off: 100, 200, 400, 800 ms apart from the unplug on (attempts counted).
  std::vector<hal::MonoNs> attempts;
  const auto tick = [&] {
    const std::uint64_t before = b->daemon().stats().camera_start_attempts;
    b->tick();
    if (b->daemon().stats().camera_start_attempts != before) attempts.push_back(b->clock().now_ns() - kMs);
  };
  tick();
  tick();
  EXPECT_TRUE(b->daemon().faults() & protocol::fault::camera);
  EXPECT_EQ(b->daemon().module_state(), ModuleState::degraded);
  EXPECT_EQ(b->daemon().latest_camera_frame(), nullptr) << "the buffer went with the device";
  EXPECT_EQ(b->daemon().stats().camera_faults, 1u);
  // The status frame says so (bit 5, DEGRADED) on its 100 ms schedule.
  for (int i = 0; i < 110; ++i) tick();
  EXPECT_TRUE(b->arm().statuses().back().status.faults & protocol::fault::camera);
  EXPECT_EQ(b->arm().statuses().back().status.module, ModuleState::degraded);
  // Depth still works: LOCATE answers, with the camera fault visible in the commit.
  const std::uint8_t id = b->arm().request(Command::locate);
  for (int i = 0; i < 300 && b->arm().results().empty(); ++i) tick();
  ASSERT_FALSE(b->arm().results().empty());
  EXPECT_EQ(b->arm().results().front().status.request_id, id);
  EXPECT_TRUE(b->arm().results().front().status.faults & protocol::fault::camera);
  while (b->clock().now_ns() - t_unplug < 1600 * kMs) tick();
  ASSERT_EQ(attempts.size(), 4u);  // +100, +300, +700, +1500 ms
  for (std::size_t i = 1; i < attempts.size(); ++i) {
    const hal::MonoNs gap = attempts[i] - attempts[i - 1];
    EXPECT_GE(gap, (100 * kMs) << i) << "attempt " << i;
    EXPECT_LE(gap, ((100 * kMs) << i) + 2 * kMs) << "attempt " << i;
  }
  EXPECT_LE(attempts.front() - t_unplug, 102 * kMs);
  EXPECT_TRUE(b->daemon().faults() & protocol::fault::camera) << "still unplugged";
  // Replugged: the next retry (at most the 3.2 s cap away) finds it, frames flow again.
  b->camera()->replug();
  const std::uint64_t frames = b->daemon().stats().camera_frames;
  ASSERT_TRUE(b->run_until([&] { return !(b->daemon().faults() & protocol::fault::camera); }, 3300));
  b->run_for(200);
  EXPECT_EQ(b->daemon().module_state(), ModuleState::ready);
  EXPECT_GE(b->daemon().stats().camera_frames - frames, 4u);
  ASSERT_NE(b->daemon().latest_camera_frame(), nullptr);
  EXPECT_GE(b->daemon().latest_camera_frame()->timestamp_ns, b->clock().now_ns() - 35 * kMs);
  EXPECT_FALSE(b->arm().statuses().back().status.faults & protocol::fault::camera);
  EXPECT_EQ(b->daemon().stats().camera_faults, 1u) << "one fault, however many retries";
}

TEST(DaemonCamera, AbsentAtStartIsAFaultNotAnErrorAndArrivesLater) {
  SimOptions o;
  SimBoard b(o);
  b.camera()->unplug();
  ASSERT_TRUE(b.start().ok()) << "a missing camera does not stop the daemon";
  b.run_for(250);
  EXPECT_TRUE(b.daemon().faults() & protocol::fault::camera);
  EXPECT_EQ(b.daemon().module_state(), ModuleState::degraded);
  b.camera()->replug();
  ASSERT_TRUE(b.run_until([&] { return !(b.daemon().faults() & protocol::fault::camera); }, 1000));
  EXPECT_EQ(b.daemon().module_state(), ModuleState::ready);
}

TEST(DaemonCamera, NoCameraConfiguredIsNoFault) {
  SimOptions o;
  o.camera = false;
  auto b = ready_board(o);
  b->run_for(500);
  EXPECT_FALSE(b->daemon().faults() & protocol::fault::camera);
  EXPECT_EQ(b->daemon().latest_camera_frame(), nullptr);
  EXPECT_EQ(b->daemon().stats().camera_start_attempts, 0u);
}

// ---- the 20 ms ack while an analysis runs ----

/// A slow board: one analysis takes 4 + 12 + 8 + 3 x 6 + 1 = 43 ms of simulated time,
/// more than the 20 ms ack budget and more than a frame period; no stage is over 12 ms.
SimOptions slow_board() {
  SimOptions o;
  o.stage_cost_ms = {4, 12, 8, 6, 1};
  return o;
}

TEST(DaemonAckDuringAnalysis, RequestsAtEveryPhaseOfAnAnalysisAreAckedWithin20ms) {
  auto b = ready_board(slow_board());
  const std::uint8_t track = b->arm().request(Command::track);
  ASSERT_TRUE(b->run_until([&] { return b->arm().results().size() >= 2; }, 400));
  // Probe: a LOCATE (answered BUSY) at every 3 ms phase over two analyses.
  hal::MonoNs worst = 0;
  for (int k = 0; k < 30; ++k) {
    const hal::MonoNs at = b->clock().now_ns() + (3 * k % 43 + 1) * kMs;
    const std::uint8_t id = b->arm().request_at(at, Command::locate);
    ASSERT_TRUE(b->run_until([&] { return !b->arm().request_pending(); }, 200));
    const hal::MonoNs sent = b->arm().last_request_ns();
    ASSERT_TRUE(b->run_until([&] { return b->arm().first_echo(id, sent) != nullptr; }, 100)) << "probe " << k;
    const StatusRecord* ack = b->arm().first_echo(id, sent);
    EXPECT_EQ(ack->status.state, RequestState::busy);
    worst = std::max(worst, ack->at_ns - sent);
    EXPECT_LE(ack->at_ns - sent, 20 * kMs) << "probe " << k;
  }
  // The probes really did land inside analyses, and TRACK went on meanwhile.
  EXPECT_GE(b->requests_during_analysis(), 20u);
  EXPECT_GT(b->stage_ms(), 1000u);
  EXPECT_TRUE(b->daemon().request_running());
  EXPECT_EQ(b->arm().results().back().status.request_id, track);
  // The worst case is the longest stage (12 ms) plus the bus's tick.
  EXPECT_LE(worst, 14 * kMs);
  // A CANCEL in the middle of an analysis: acked within 20 ms, nothing of it after.
  const hal::MonoNs at = b->clock().now_ns() + 10 * kMs;
  const std::uint8_t cancel = b->arm().request_at(at, Command::cancel);
  const std::uint64_t in_analysis = b->requests_during_analysis();
  ASSERT_TRUE(b->run_until([&] { return !b->arm().request_pending(); }, 100));
  const hal::MonoNs sent = b->arm().last_request_ns();
  ASSERT_TRUE(b->run_until([&] { return b->arm().first_echo(cancel, sent) != nullptr; }, 50));
  const StatusRecord* ack = b->arm().first_echo(cancel, sent);
  EXPECT_EQ(ack->status.state, RequestState::cancelled);
  EXPECT_LE(ack->at_ns - sent, 20 * kMs);
  const std::uint64_t frames = b->arm().data_frames();
  b->run_for(300);
  EXPECT_EQ(b->arm().data_frames(), frames) << "no data frame after the CANCEL ack";
  EXPECT_FALSE(b->daemon().request_running());
  if (b->requests_during_analysis() > in_analysis) {
    EXPECT_GE(b->daemon().stats().analyses_abandoned, 1u) << "the CANCEL landed mid-analysis";
  }
}

TEST(DaemonAckDuringAnalysis, ASlowAnalysisStillCommitsTheRightObjectWithAnHonestAge) {
  auto b = ready_board(slow_board());
  const hal::MonoNs t0 = b->clock().now_ns();
  const std::uint8_t id = b->arm().request(Command::locate);
  ASSERT_TRUE(b->run_until([&] { return !b->arm().results().empty(); }, 500));
  const StatusRecord* ack = b->arm().first_echo(id, t0);
  ASSERT_NE(ack, nullptr);
  EXPECT_LE(ack->at_ns - t0, 20 * kMs);
  const protocol::CommittedResult& r = b->arm().results().front();
  // ResultAge covers the analysis: capture -> commit is at least the 43 ms it took.
  EXPECT_GE(r.status.age_4ms * 4, 40);
  EXPECT_GE(r.capture_ns, t0 - 4 * kMs) << "captured after the request";
  const Superquadric got = b->to_camera(r.result, FrameSel::camera);
  EXPECT_EQ(b->nearest_truth(got.t), 0);
  EXPECT_LT(eval::evaluate(got, b->scene().objects[0]).centroid_m, 0.008);
}

TEST(DaemonAckDuringAnalysis, EstopDuringAnAnalysisSendsNothingOfIt) {
  auto b = ready_board(slow_board());
  b->arm().request(Command::track);
  ASSERT_TRUE(b->run_until([&] { return b->arm().results().size() >= 1; }, 400));
  // Edges at several phases of the following analyses.
  for (int k = 0; k < 6; ++k) {
    const std::size_t n = b->arm().results().size();
    if (!b->daemon().request_running()) b->arm().request(Command::track);
    ASSERT_TRUE(b->run_until([&] { return b->arm().results().size() > n; }, 400));
    const hal::MonoNs on = b->clock().now_ns() + (5 + 7 * k) * kMs;
    ASSERT_TRUE(b->gpio().schedule("SQ_ESTOP", true, on).ok());
    b->run_for(150);
    // A frame arriving at t was sent at t - 1 ms: nothing was sent at or after the edge.
    EXPECT_LE(b->arm().last_data_ns(), on) << "phase " << k;
    EXPECT_FALSE(b->daemon().request_running());
    EXPECT_EQ(b->daemon().request_state(), RequestState::estop);
    ASSERT_TRUE(b->gpio().schedule("SQ_ESTOP", false, b->clock().now_ns() + kMs).ok());
    b->run_for(5);
  }
}

}  // namespace
}  // namespace sqpose::app::sim
