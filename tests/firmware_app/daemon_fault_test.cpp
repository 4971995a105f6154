// SPDX-License-Identifier: BSD-3-Clause
// Fault injection on the simulated board, on simulated time (the table is
// docs/reliability-faults.md). Each test injects one fault and checks what crossed the
// bus: the states reported, no stale or made-up pose ever committed, recovery when the
// fault clears.
#include <gtest/gtest.h>
#include <unistd.h>

#include <cstdio>
#include <fstream>
#include <sstream>

#include "daemon_rig.hpp"
#include "sqpose/hal/can_error.hpp"
#include "sqpose/synth/metrics.hpp"
#include "test_env.hpp"

namespace sqpose::app::sim {
namespace {

struct FaultTest : DaemonRig {
  /// Every committed result: captured after its request, and one of the scene's objects.
  void expect_every_result_fresh_and_real(hal::MonoNs request_ns, const char* what) {
    for (const protocol::CommittedResult& r : b->arm().results()) {
      EXPECT_GE(r.capture_ns, request_ns - 4 * kMs) << what << ": captured before the request";
      const Superquadric got = b->to_camera(r.result, FrameSel::camera);
      const int k = b->nearest_truth(got.t);
      ASSERT_GE(k, 0);
      EXPECT_LT((b->scene().objects[static_cast<std::size_t>(k)].t - got.t).norm(), 0.02) << what;
    }
  }
  void inject_error(std::uint32_t classes) {
    hal::RawCanFrame e;
    e.can_id = hal::RawCanFrame::kErrFlag | classes;
    e.len = 8;
    b->bus().a().inject(e);
  }
};

// ---- CAN ----

TEST_F(FaultTest, BusOffStopsSendingAndAfterTheRestartNothingStaleIsSent) {
  const hal::MonoNs t0 = b->clock().now_ns();
  b->arm().request(Command::track);
  ASSERT_TRUE(b->run_until([&] { return b->arm().results().size() >= 2; }, 200));
  // The controller goes bus-off; a bus-off node neither sends nor hears (the arm's frames
  // do not reach it: modelled by the arm falling silent for the PM).
  inject_error(hal::can_error::kBusOff);
  b->run_for(1);
  b->arm().set_alive(false);
  ASSERT_EQ(b->bus().a().state(), hal::LinkState::bus_off);
  const std::size_t statuses = b->arm().statuses().size();
  const std::uint64_t data = b->arm().data_frames();
  b->run_for(600);
  EXPECT_EQ(b->arm().statuses().size(), statuses) << "nothing left the PM";
  EXPECT_EQ(b->arm().data_frames(), data);
  EXPECT_FALSE(b->daemon().healthy()) << "the watchdog is not kicked while bus-off";
  EXPECT_GT(b->daemon().stats().frames_link_down, 0u) << "frames not analysed: nowhere to send";
  EXPECT_FALSE(b->daemon().request_running()) << "TRACK stopped: the controller was lost";
  // Restart (the kernel's restart-ms): frames flow again, first the state of things.
  inject_error(hal::can_error::kRestarted);
  b->arm().set_alive(true);
  const hal::MonoNs restart = b->clock().now_ns();
  b->run_for(150);
  ASSERT_GT(b->arm().statuses().size(), statuses);
  const protocol::StatusMsg& first = b->arm().statuses()[statuses].status;
  EXPECT_EQ(first.state, RequestState::cancelled);
  EXPECT_EQ(first.result_tag, 0);
  EXPECT_EQ(b->arm().data_frames(), data) << "no result of the old TRACK after the restart";
  EXPECT_TRUE(b->daemon().healthy());
  EXPECT_EQ(b->daemon().module_state(), ModuleState::ready);
  // A new request is answered from a frame captured after it.
  b->arm().clear();
  const hal::MonoNs t1 = b->clock().now_ns();
  b->arm().request(Command::locate);
  ASSERT_TRUE(b->run_until([&] { return !b->arm().results().empty(); }, 300));
  expect_every_result_fresh_and_real(t1, "after bus-off");
  EXPECT_GE(t1, restart);
  (void)t0;
}

TEST_F(FaultTest, AResultTheLinkRefusesIsNotCommittedAndTheRequestGoesOnWithAFreshFrame) {
  // A short bus-off during a LOCATE (shorter than the controller timeout): the result
  // cannot go out; after the restart the LOCATE is answered from a frame captured after
  // the restart, with an honest age.
  const hal::MonoNs t0 = b->clock().now_ns();
  const std::uint8_t id = b->arm().request(Command::locate, FrameSel::camera, 0, SelectMode::nearest, 1000);
  b->run_for(2);
  ASSERT_NE(echo(id, t0), nullptr);
  inject_error(hal::can_error::kBusOff);
  b->run_for(150);
  EXPECT_TRUE(b->daemon().request_running());
  EXPECT_TRUE(b->arm().results().empty());
  inject_error(hal::can_error::kRestarted);
  const hal::MonoNs restart = b->clock().now_ns();
  ASSERT_TRUE(b->run_until([&] { return !b->arm().results().empty(); }, 300));
  const protocol::CommittedResult& r = b->arm().results().front();
  EXPECT_EQ(r.status.request_id, id);
  EXPECT_GE(r.capture_ns, restart - 4 * kMs) << "a frame from after the restart, not one kept from before";
  EXPECT_LE(r.status.age_4ms * 4, 40) << "its age is honest";
  // And a TX queue that refuses frames (a flood winning arbitration): no commit goes out
  // without all its parts; the request waits for the next frame.
  b->arm().clear();
  const hal::MonoNs t1 = b->clock().now_ns();
  b->arm().request(Command::locate);
  b->run_for(2);
  const std::uint64_t unsent = b->daemon().stats().results_unsent;
  b->bus().a().set_tx_full(true);
  b->run_for(100);
  EXPECT_GT(b->daemon().stats().results_unsent, unsent);
  b->bus().a().set_tx_full(false);
  ASSERT_TRUE(b->run_until([&] { return !b->arm().results().empty(); }, 200));
  EXPECT_EQ(b->arm().assembler().incomplete(), 0u);
  expect_every_result_fresh_and_real(t1, "after TX full");
}

TEST_F(FaultTest, ControllerSilenceStopsTrackAndItsReturnSendsNothingStale) {
  b->arm().request(Command::track);
  ASSERT_TRUE(b->run_until([&] { return b->arm().results().size() >= 2; }, 200));
  b->arm().set_alive(false);
  b->run_for(500);
  EXPECT_FALSE(b->daemon().request_running());
  EXPECT_TRUE(last_status().faults & protocol::fault::controller_lost);
  EXPECT_EQ(last_status().module, ModuleState::degraded);
  EXPECT_EQ(last_status().state, RequestState::cancelled);
  const std::uint64_t data = b->arm().data_frames();
  b->arm().set_alive(true);
  b->run_for(300);
  EXPECT_EQ(b->arm().data_frames(), data) << "TRACK does not resume by itself";
  EXPECT_FALSE(last_status().faults & protocol::fault::controller_lost);
  EXPECT_EQ(last_status().module, ModuleState::ready);
  b->arm().clear();
  const hal::MonoNs t = b->clock().now_ns();
  b->arm().request(Command::track);
  ASSERT_TRUE(b->run_until([&] { return b->arm().results().size() >= 3; }, 300));
  expect_every_result_fresh_and_real(t, "after the controller's return");
}

/// A third node at full bus load: 4 frames per ms (500 kbit/s of 8-byte frames is about
/// 3.7k frames/s): in-block requests with bad CRCs, frames under an unused identifier of
/// the PM's block, and foreign identifiers the filter drops. (A node replaying valid
/// frames is an attack the protocol cannot tell from the arm: CAN has no authentication.)
struct Flood {
  SimBoard* b = nullptr;
  CanFrame replay{};
  std::uint64_t garbage = 0, unused = 0, foreign = 0;
  static void fn(void* ctx, hal::MonoNs /*now*/) {
    auto& f = *static_cast<Flood*>(ctx);
    const auto put = [&](std::uint32_t id, const std::array<std::uint8_t, 8>& d) {
      hal::RawCanFrame r;
      r.can_id = id;
      r.len = 8;
      r.data = d;
      f.b->bus().a().inject(r);
    };
    std::array<std::uint8_t, 8> bad = f.replay.data;
    bad[0] ^= 0x5A;  // CRC wrong
    put(f.replay.id, bad);
    put(f.replay.id + 5u, f.replay.data);
    put(0x100, bad);
    put(0x7FF, bad);
    f.garbage += 1;
    f.unused += 1;
    f.foreign += 2;
  }
};

TEST_F(FaultTest, AFloodAtFullBusLoadIsCountedAndRequestsStillGetTheirAcksAndResults) {
  Flood fl;
  fl.b = b.get();
  const protocol::MessageIds ids = b->config().ids;
  fl.replay = protocol::encode(ids, protocol::PoseRequest{250, Command::locate, 0, FrameSel::camera,
                                                          SelectMode::nearest, 0},
                               3);
  const auto rx0 = b->daemon().rx_stats();
  const std::uint64_t filtered0 = b->bus().a().stats().rx_filtered;
  const std::uint64_t req0 = b->daemon().stats().requests;
  b->set_background(&Flood::fn, &fl);
  b->run_for(200);
  // Legitimate traffic in the flood.
  const hal::MonoNs t = b->clock().now_ns();
  const std::uint8_t track = b->arm().request(Command::track);
  ASSERT_TRUE(b->run_until([&] { return b->arm().results().size() >= 20; }, 1200));
  const StatusRecord* ack = echo(track, t);
  ASSERT_NE(ack, nullptr);
  EXPECT_LE(ack->at_ns - t, 20 * kMs);
  const hal::MonoNs tb = b->clock().now_ns();
  const std::uint8_t busy = b->arm().request(Command::locate);
  b->run_for(20);
  ASSERT_NE(echo(busy, tb), nullptr);
  EXPECT_EQ(echo(busy, tb)->status.state, RequestState::busy);
  const hal::MonoNs tc = b->clock().now_ns();
  const std::uint8_t cancel = b->arm().request(Command::cancel);
  b->run_for(20);
  ASSERT_NE(echo(cancel, tc), nullptr);
  EXPECT_LE(echo(cancel, tc)->at_ns - tc, 20 * kMs);
  b->set_background(nullptr, nullptr);
  b->run_for(5);
  const auto& rx = b->daemon().rx_stats();
  EXPECT_EQ(b->bus().a().stats().rx_overflow, 0u) << "the loop kept up: nothing lost in the queue";
  EXPECT_EQ(rx.bad_crc - rx0.bad_crc, fl.garbage);
  EXPECT_EQ(b->bus().a().stats().rx_filtered - filtered0, fl.foreign);
  EXPECT_EQ(rx.unexpected_id - rx0.unexpected_id, fl.unused);
  EXPECT_EQ(b->daemon().stats().requests - req0, 2u) << "TRACK and CANCEL ran, nothing else";
  EXPECT_EQ(b->daemon().stats().controller_losses, 0u) << "AC_Alive still got through";
  EXPECT_EQ(b->arm().rx_stats().rejected(), 0u);
  expect_every_result_fresh_and_real(t, "in the flood");
}

// ---- depth transport ----

struct LossCase {
  double loss;
  const char* name;
};

TEST_F(FaultTest, DepthPacketLossNeverGivesAMadeUpPose) {
  // Packets cut from each frame and dropped at random, the rest through the Kinect
  // reassembler (holes are invalid pixels; a gap of more than 5 packets abandons the
  // frame). Every committed result is a real object, captured after its request; where
  // too little arrives the daemon says so (NO_TARGET/TIMEOUT, or SENSOR_FAULT when no
  // frame completes for 500 ms) instead of guessing.
  // Four LOCATEs a loss rate; two under qemu (SQPOSE_EMULATED), where each costs seconds.
  const int requests = test::emulated() ? 2 : 4;
  for (const LossCase c : {LossCase{0.01, "1 %"}, LossCase{0.10, "10 %"}, LossCase{0.50, "50 %"}}) {
    b = std::make_unique<SimBoard>(opts());
    ASSERT_TRUE(b->start().ok());
    b->depth().set_packet_loss(c.loss);
    b->run_for(250);
    int results = 0, refused = 0, ended = 0;
    for (int i = 0; i < requests; ++i) {
      b->arm().clear();
      const hal::MonoNs t = b->clock().now_ns();
      const std::uint8_t id = b->arm().request(Command::locate, FrameSel::camera, 0, SelectMode::nearest, 600);
      b->run_for(2);
      const StatusRecord* ack = echo(id, t);
      ASSERT_NE(ack, nullptr) << c.name;
      if (ack->status.state != RequestState::accepted) {
        EXPECT_EQ(ack->status.state, RequestState::sensor_fault) << c.name;
        ++refused;
        b->run_for(100);
        continue;
      }
      b->run_until([&] { return !b->daemon().request_running(); }, 700);
      b->run_for(2);  // the commit reaches the arm a tick later
      EXPECT_FALSE(b->daemon().request_running());
      if (!b->arm().results().empty()) {
        ++results;
        expect_every_result_fresh_and_real(t, c.name);
        const Superquadric got = b->to_camera(b->arm().results().front().result, FrameSel::camera);
        EXPECT_EQ(b->nearest_truth(got.t), 0) << c.name << ": the nearest object";
      } else {
        ++ended;
        const RequestState s = b->daemon().request_state();
        EXPECT_TRUE(s == RequestState::no_target || s == RequestState::timeout || s == RequestState::sensor_fault)
            << c.name << ": " << protocol::to_string(s);
      }
    }
    const hal::DepthStats ds = b->depth().stats();
    std::printf("packet loss %s: %llu packets lost, %llu frames (%llu incomplete), %llu abandoned; "
                "%llu analysed, %llu skipped (> %d lost); LOCATE: %d results, %d ended without, %d refused\n",
                c.name, static_cast<unsigned long long>(ds.packets_lost), static_cast<unsigned long long>(ds.frames),
                static_cast<unsigned long long>(ds.frames_incomplete), static_cast<unsigned long long>(ds.resyncs),
                static_cast<unsigned long long>(b->daemon().stats().frames_analysed),
                static_cast<unsigned long long>(b->daemon().stats().frames_incomplete_skipped),
                b->config().max_lost_packets, results, ended, refused);
    if (c.loss < 0.05) {
      EXPECT_EQ(results, requests) << c.name << ": light loss does not stop the answers";
    }
    if (c.loss > 0.3) {
      EXPECT_EQ(b->daemon().module_state(), ModuleState::fault) << "no usable depth stream: SENSOR_FAULT";
    }
    // The loss clears: frames complete again, READY, answers.
    b->depth().set_packet_loss(0);
    b->run_for(100);
    EXPECT_EQ(b->daemon().module_state(), ModuleState::ready) << c.name;
    b->arm().clear();
    const hal::MonoNs t = b->clock().now_ns();
    b->arm().request(Command::locate);
    ASSERT_TRUE(b->run_until([&] { return !b->arm().results().empty(); }, 300)) << c.name;
    expect_every_result_fresh_and_real(t, c.name);
  }
}

// ---- e-stop ----

TEST_F(FaultTest, EstopTogglingDuringTrackNeverLetsAResultOutWhileActive) {
  // Slow analysis (edges land mid-analysis) and a chattering e-stop: 10 cycles of 20 ms
  // active, 60 ms released; in each released window the arm asks for TRACK again.
  b = std::make_unique<SimBoard>([] {
    SimOptions o;
    o.stage_cost_ms = {2, 5, 3, 2, 1};
    return o;
  }());
  ASSERT_TRUE(b->start().ok());
  b->run_for(250);
  b->arm().request(Command::track);
  ASSERT_TRUE(b->run_until([&] { return !b->arm().results().empty(); }, 200));
  const hal::MonoNs start = b->clock().now_ns() + 10 * kMs;
  struct Window {
    hal::MonoNs on, off;
  };
  std::array<Window, 10> w{};
  for (std::size_t k = 0; k < w.size(); ++k) {
    w[k].on = start + static_cast<hal::MonoNs>(k) * 80 * kMs + static_cast<hal::MonoNs>(k % 3) * 7 * kMs;
    w[k].off = w[k].on + 20 * kMs;
    ASSERT_TRUE(b->gpio().schedule("SQ_ESTOP", true, w[k].on).ok());
    ASSERT_TRUE(b->gpio().schedule("SQ_ESTOP", false, w[k].off).ok());
  }
  int estop_ends = 0, refusals = 0;
  for (std::size_t k = 0; k < w.size(); ++k) {
    const std::uint64_t data_before = b->arm().data_frames();
    while (b->clock().now_ns() < w[k].on + 10 * kMs) b->tick();
    // Within the active window: the request has ended ESTOP, a new TRACK is refused.
    if (b->daemon().request_state() == RequestState::estop) ++estop_ends;
    const hal::MonoNs tr = b->clock().now_ns();
    const std::uint8_t id = b->arm().request(Command::track);
    b->run_for(2);
    if (echo(id, tr) && echo(id, tr)->status.state == RequestState::estop) ++refusals;
    EXPECT_TRUE(b->daemon().faults() & protocol::fault::estop);
    while (b->clock().now_ns() < w[k].off) b->tick();
    // Nothing sent at or after the edge while it lasted (a frame arriving at t left at t - 1 ms).
    if (b->arm().data_frames() != data_before) {
      EXPECT_LE(b->arm().last_data_ns(), w[k].on) << "window " << k;
    }
    // Statuses sent while it was active say e-stop and DEGRADED.
    for (const StatusRecord& s : b->arm().statuses()) {
      if (s.at_ns - kMs > w[k].on + 2 * kMs && s.at_ns - kMs < w[k].off) {
        EXPECT_TRUE(s.status.faults & protocol::fault::estop);
        EXPECT_EQ(s.status.module, ModuleState::degraded);
      }
    }
    // Released: TRACK again (it does not resume by itself).
    b->run_for(3);
    EXPECT_FALSE(b->daemon().faults() & protocol::fault::estop);
    b->arm().request(Command::track);
  }
  EXPECT_EQ(refusals, static_cast<int>(w.size()));
  EXPECT_GE(estop_ends, 8) << "TRACK was running into most windows and ended ESTOP";
  b->run_for(200);
  EXPECT_EQ(b->daemon().module_state(), ModuleState::ready);
  EXPECT_TRUE(b->daemon().request_running()) << "the last TRACK streams";
}

// ---- configuration ----

TEST(FaultConfig, AConfigFileReplacedWhileRunningChangesNothingUntilRestart) {
  // The promise (firmware_app/README.md): the file is read once at start-up; replacing it
  // (or SIGHUP, tests sqposed.sighup_*) reloads nothing; a restart applies it.
  char dir[] = "/tmp/sqpose-conf-XXXXXX";
  ASSERT_NE(::mkdtemp(dir), nullptr);
  const std::string path = std::string(dir) + "/sqposed.conf";
  {
    std::ofstream(path) << "[can]\nbase_id = 0x680\n[timeouts]\nresult_timeout_ms = 800\n";
  }
  auto cfg = load_config(path);
  ASSERT_TRUE(cfg) << message(cfg.error()).c_str();
  SimOptions o;
  o.config = *cfg;
  SimBoard b(o);
  ASSERT_TRUE(b.start().ok());
  b.run_for(250);
  // Replaced: another base id, then garbage, then a file that is gone.
  {
    std::ofstream(path + ".new") << "[can]\nbase_id = 0x300\n";
  }
  ASSERT_EQ(::rename((path + ".new").c_str(), path.c_str()), 0);
  b.run_for(200);
  {
    std::ofstream(path) << "this is not [an ini file\n";
  }
  b.run_for(200);
  ::unlink(path.c_str());
  b.run_for(200);
  EXPECT_EQ(b.daemon().module_state(), ModuleState::ready);
  b.arm().request(Command::locate);  // the arm still on base 0x680
  ASSERT_TRUE(b.run_until([&] { return !b.arm().results().empty(); }, 300));
  EXPECT_EQ(b.bus().a().stats().rx_filtered, 0u);
  ::rmdir(dir);
}

// ---- storage ----

TEST_F(FaultTest, DiskFullWhenStoringAModelEndsLearnStoreFailedAndKeepsTheOldSlot) {
  if (::access("/dev/full", W_OK) != 0) GTEST_SKIP() << "no /dev/full on this machine";
  // Learn slot 2 (the largest object: the box), then fill the disk and learn slot 2 again
  // from another object (the nearest: the can).
  b->arm().request(Command::learn, FrameSel::camera, 2, SelectMode::largest);
  ASSERT_TRUE(b->run_until([&] { return !b->arm().results().empty(); }, 500));
  const Model old = b->models().slot(2);
  ASSERT_TRUE(old.used);
  const auto read = [&] {
    std::ifstream in(b->config().models_path);
    std::stringstream s;
    s << in.rdbuf();
    return s.str();
  };
  const std::string before = read();
  // Disk full, for real: the temporary file is /dev/full, whose writes fail with ENOSPC.
  const std::string tmp = b->config().models_path + ".tmp";
  ASSERT_EQ(::symlink("/dev/full", tmp.c_str()), 0);
  b->arm().clear();
  const hal::MonoNs t = b->clock().now_ns();
  const std::uint8_t id = b->arm().request(Command::learn, FrameSel::camera, 2, SelectMode::nearest);
  b->run_for(2);
  b->run_until([&] { return !b->daemon().request_running(); }, 500);
  b->run_for(2);
  ASSERT_NE(echo(id, t), nullptr);
  EXPECT_EQ(echo(id, t)->status.state, RequestState::accepted);
  EXPECT_EQ(b->daemon().request_state(), RequestState::store_failed);
  EXPECT_EQ(last_status().state, RequestState::store_failed);
  EXPECT_EQ(last_status().request_id, id);
  EXPECT_TRUE(b->arm().results().empty()) << "nothing committed for a LEARN that did not store";
  EXPECT_EQ(b->daemon().stats().models_store_failed, 1u);
  // The old slot is intact, in memory and on disk.
  EXPECT_EQ(read(), before);
  EXPECT_TRUE(b->models().slot(2).used);
  EXPECT_EQ(b->models().slot(2).semi_axes, old.semi_axes);
  ModelStore again(b->config().models_path, b->config().model_slots);
  const Status loaded = again.load();
  ASSERT_TRUE(loaded.ok()) << loaded.message().c_str();
  EXPECT_TRUE(again.slot(2).semi_axes.isApprox(old.semi_axes, 1e-4));
  EXPECT_EQ(b->daemon().module_state(), ModuleState::ready) << "a full disk is not a sensor fault";
  // LOCATE by class 2 still finds the box.
  b->arm().request(Command::locate, FrameSel::camera, 2);
  ASSERT_TRUE(b->run_until([&] { return !b->arm().results().empty(); }, 500));
  EXPECT_EQ(b->nearest_truth(b->to_camera(b->arm().results().front().result, FrameSel::camera).t), 1);
  // Space again (the failed store removed its temporary): LEARN works.
  EXPECT_NE(::access(tmp.c_str(), F_OK), 0);
  b->arm().clear();
  b->arm().request(Command::learn, FrameSel::camera, 2, SelectMode::nearest);
  ASSERT_TRUE(b->run_until([&] { return !b->arm().results().empty(); }, 500));
  EXPECT_EQ(b->arm().results().front().status.object_class, 2);
  EXPECT_NE(read(), before);
}

}  // namespace
}  // namespace sqpose::app::sim
