// SPDX-License-Identifier: BSD-3-Clause
// End to end on the simulated board, on simulated time: the simulated arm controller
// speaks the protocol on the in-memory CAN bus, the daemon answers from a rendered
// Kinect-like scene. Every expectation is about what crossed the bus.
#include <gtest/gtest.h>

#include <algorithm>
#include <fstream>
#include <sstream>

#include "daemon_rig.hpp"
#include "scene_frames.hpp"
#include "sqpose/synth/metrics.hpp"

namespace sqpose::app::sim {
namespace {

struct SimTest : DaemonRig {
  SimOptions opts() override {
    SimOptions o;
    o.keep_logs = true;
    return o;
  }
};

TEST_F(SimTest, LocateIsAckedWithin20msAndCommitsTheNearestObjectWithinFitAccuracy) {
  for (FrameSel frame : {FrameSel::camera, FrameSel::robot_base}) {
    b->arm().clear();
    const hal::MonoNs t0 = b->clock().now_ns();
    const std::uint8_t id = b->arm().request(Command::locate, frame);
    ASSERT_TRUE(wait_results(1, 500));
    const StatusRecord* ack = b->arm().first_echo(id, t0);
    ASSERT_NE(ack, nullptr);
    EXPECT_EQ(ack->status.state, RequestState::accepted);
    EXPECT_EQ(ack->status.result_tag, 0);
    EXPECT_LE(ack->at_ns - t0, 20 * kMs);
    const protocol::CommittedResult& r = b->arm().results().front();
    EXPECT_EQ(r.status.request_id, id);
    EXPECT_EQ(r.status.state, RequestState::result_ready);
    EXPECT_EQ(r.status.module, ModuleState::ready);
    // One frame period + nothing (analysis takes no simulated time): within 34 ms.
    EXPECT_LE(r.commit_ns - t0, 34 * kMs);
    // The depth frame used was captured after the request (never stale data).
    EXPECT_GE(r.capture_ns, t0 - 4 * kMs);  // age is quantised to 4 ms
    // The answer is the nearest object of the scene, within the fit's accuracy
    // (docs/fitting.md: ~1.5 mm median centroid error, IoU ~0.95 on single views).
    const Superquadric got = b->to_camera(r.result, frame);
    const int k = b->nearest_truth(got.t);
    EXPECT_EQ(k, 0) << "the can is the nearest object of the demo scene";
    const eval::ObjectError e = eval::evaluate(got, b->scene().objects[static_cast<std::size_t>(k)]);
    EXPECT_LT(e.centroid_m, 0.008);
    EXPECT_LT(e.axis_deg, 10.0);
    EXPECT_GT(e.iou, 0.7);
    EXPECT_EQ(r.result.objects_seen, 3);
    EXPECT_GT(r.status.confidence, 100);  // > 50 %
    EXPECT_FALSE(b->daemon().request_running());
  }
  // Camera and base answers describe the same object: the extrinsics were applied.
  ASSERT_EQ(b->arm().results().size(), 1u);
  EXPECT_GT(b->arm().assembler().committed(), 0u);
  EXPECT_EQ(b->arm().assembler().incomplete(), 0u);
}

// A piece of an object cut off by a depth step (here a patch of the box's face sunk 3 cm,
// inside the box) is a part of the box's fit, not an object of its own: the arm is told
// three objects, as the scene has.
void sink_patch_of_the_box(synth::DepthFrame& f, const synth::KinectModel& cam) {
  const Vec3d c = demo_scene().objects[1].t;
  const int uc = static_cast<int>(cam.fx * c.x() / c.z() + cam.cx), vc = static_cast<int>(cam.fy * c.y() / c.z() + cam.cy);
  for (int v = vc - 10; v < vc + 10; ++v)
    for (int u = uc - 10; u < uc + 10; ++u) f.depth[f.index(u, v)] += 0.03f;
}

TEST(SimParts, APartOfAnObjectIsNotCountedAsAnObjectOnTheBus) {
  SimOptions o;
  o.edit_depth = &sink_patch_of_the_box;
  SimBoard b(o);
  ASSERT_TRUE(b.start().ok());
  b.run_for(250);
  ASSERT_EQ(b.daemon().module_state(), ModuleState::ready);
  b.arm().request(Command::locate, FrameSel::camera);
  ASSERT_TRUE(b.run_until([&] { return !b.arm().results().empty(); }, 500));
  const protocol::CommittedResult& r = b.arm().results().front();
  // The frame did split: four clusters, the patch one of them and joined to the box.
  const scene::SceneResult& sc = b.daemon().last_scene();
  ASSERT_EQ(sc.objects.size(), 4u);
  std::size_t parts = 0;
  for (const scene::SceneObject& obj : sc.objects) parts += obj.part_of >= 0;
  EXPECT_EQ(parts, 1u);
  EXPECT_EQ(r.result.objects_seen, 3);
  // The answer is still the can, the nearest object.
  EXPECT_EQ(b.nearest_truth(b.to_camera(r.result, FrameSel::camera).t), 0);
}

TEST_F(SimTest, SelectLargestPicksTheLargestObject) {
  b->arm().request(Command::locate, FrameSel::camera, 0, SelectMode::largest);
  ASSERT_TRUE(wait_results(1, 500));
  const Superquadric got = b->to_camera(b->arm().results().front().result, FrameSel::camera);
  EXPECT_EQ(b->nearest_truth(got.t), 1);  // the box
}

TEST_F(SimTest, TrackStreamsUntilCancel) {
  const std::uint8_t id = b->arm().request(Command::track);
  ASSERT_TRUE(wait_results(5, 400));
  // Every result its own tag, in order, all committed for the TRACK request.
  const auto& rs = b->arm().results();
  for (std::size_t i = 1; i < rs.size(); ++i) {
    EXPECT_EQ(rs[i].tag, rs[i - 1].tag % 15 + 1);
    EXPECT_EQ(rs[i].status.request_id, id);
    EXPECT_GT(rs[i].commit_ns, rs[i - 1].commit_ns);
  }
  const hal::MonoNs tc = b->clock().now_ns();
  const std::uint8_t cancel = b->arm().request(Command::cancel);
  b->run_for(2);
  const StatusRecord* ack = b->arm().first_echo(cancel, tc);
  ASSERT_NE(ack, nullptr);
  EXPECT_EQ(ack->status.state, RequestState::cancelled);
  const std::size_t results = rs.size();
  const std::uint64_t frames = b->arm().data_frames();
  b->run_for(300);
  EXPECT_EQ(b->arm().results().size(), results);
  EXPECT_EQ(b->arm().data_frames(), frames) << "no data frame after the CANCEL ack";
  EXPECT_FALSE(b->daemon().request_running());
  EXPECT_EQ(last_status().state, RequestState::cancelled);
}

TEST_F(SimTest, CorruptStaleDuplicateAndWrongIdFramesAreRejectedAndCounted) {
  const protocol::MessageIds ids = b->config().ids;
  auto& tx = b->arm().counters();
  const auto before = b->daemon().rx_stats();
  const std::uint64_t requests = b->daemon().stats().requests;
  protocol::PoseRequest req{200, Command::locate, 0, FrameSel::camera, SelectMode::nearest, 0};
  // Corrupted CRC.
  CanFrame f = protocol::encode(ids, req, tx.next(protocol::Offset::request));
  f.data[3] ^= 0x02;
  b->arm().send_raw(f);
  // A request payload under the alive identifier.
  CanFrame w = protocol::encode(ids, req, tx.next(protocol::Offset::request));
  w.id = ids.id(protocol::Offset::alive);
  b->arm().send_raw(w);
  // A frame of the PM's own (status) sent by the arm (the link's filter drops it), and an
  // unused id of the PM's half of the block (the receiver drops it).
  b->arm().send_raw(protocol::encode(ids, protocol::StatusMsg{}, 0));
  CanFrame unused = f;
  unused.id = static_cast<std::uint16_t>(ids.base + 5);
  b->arm().send_raw(unused);
  // A short frame.
  CanFrame s = protocol::encode(ids, req, tx.next(protocol::Offset::request));
  s.dlc = 6;
  b->arm().send_raw(s);
  b->run_for(5);
  EXPECT_EQ(b->daemon().stats().requests, requests) << "nothing was executed";
  EXPECT_EQ(b->arm().first_echo(200, 0), nullptr) << "nothing was acknowledged";
  // A good one, then the same frame again (duplicate), then a stale one (old counter).
  const std::uint8_t c = tx.next(protocol::Offset::request);
  const CanFrame good = protocol::encode(ids, req, c);
  b->arm().send_raw(good);
  b->arm().send_raw(good);
  b->arm().send_raw(protocol::encode(ids, req, static_cast<std::uint8_t>((c + 10) & 0x0F)));
  ASSERT_TRUE(wait_results(1, 500));
  const auto& after = b->daemon().rx_stats();
  EXPECT_EQ(after.bad_crc - before.bad_crc, 2u);
  EXPECT_EQ(after.unexpected_id - before.unexpected_id, 1u);
  EXPECT_EQ(b->bus().a().stats().rx_filtered, 1u);
  EXPECT_EQ(after.bad_dlc - before.bad_dlc, 1u);
  EXPECT_EQ(after.duplicate - before.duplicate, 1u);
  EXPECT_EQ(after.sequence - before.sequence, 1u);
  EXPECT_EQ(b->daemon().stats().requests, requests + 1) << "the good request ran once";
  EXPECT_EQ(b->arm().results().front().status.request_id, 200);
  // Frames outside the block never reach the daemon (the link's filter counts them).
  CanFrame foreign = good;
  foreign.id = 0x123;
  b->arm().send_raw(foreign);
  b->run_for(2);
  EXPECT_EQ(b->bus().a().stats().rx_filtered, 2u);
}

TEST_F(SimTest, ResendOfTheSameRequestIsAnsweredNotRerun) {
  const hal::MonoNs t0 = b->clock().now_ns();
  const std::uint8_t id = b->arm().request(Command::locate);
  b->run_for(1);
  b->arm().resend();
  b->arm().resend();
  ASSERT_TRUE(wait_results(1, 500));
  b->run_for(100);
  EXPECT_EQ(b->arm().results().size(), 1u);
  EXPECT_EQ(b->daemon().stats().request_resends, 2u);
  int echoes = 0;
  for (const auto& s : b->arm().statuses()) echoes += s.at_ns >= t0 && s.status.request_id == id;
  EXPECT_GE(echoes, 3);
}

TEST_F(SimTest, AResendOfTheRunningRequestAfterABusyRefusalIsAResendNotBusy) {
  // TRACK runs; a LOCATE is refused BUSY (now the last id answered); then the arm resends
  // the TRACK (its echo was lost): the running request's id, so a resend (docs/can-protocol.md:
  // "the running (or last) request"), answered with the current status, not BUSY.
  const protocol::MessageIds ids = b->config().ids;
  const std::uint8_t track = b->arm().request(Command::track);
  ASSERT_TRUE(wait_results(1, 200));
  const hal::MonoNs t = b->clock().now_ns();
  const std::uint8_t loc = b->arm().request(Command::locate);
  b->run_for(2);
  ASSERT_NE(b->arm().first_echo(loc, t), nullptr);
  ASSERT_EQ(b->arm().first_echo(loc, t)->status.state, RequestState::busy);
  const std::uint64_t refused = b->daemon().stats().refused, resends = b->daemon().stats().request_resends;
  const hal::MonoNs t2 = b->clock().now_ns();
  const protocol::PoseRequest again{track, Command::track, 0, FrameSel::camera, SelectMode::nearest, 0};
  b->arm().send_raw(protocol::encode(ids, again, b->arm().counters().next(protocol::Offset::request)));
  b->run_for(2);
  EXPECT_EQ(b->daemon().stats().refused, refused) << "not refused BUSY";
  EXPECT_EQ(b->daemon().stats().request_resends, resends + 1);
  const StatusRecord* echo = b->arm().first_echo(track, t2);
  ASSERT_NE(echo, nullptr);
  EXPECT_EQ(echo->status.state, RequestState::in_progress);
  EXPECT_TRUE(b->daemon().request_running());
  const std::size_t n = b->arm().results().size();
  ASSERT_TRUE(wait_results(n + 2, 200)) << "TRACK goes on";
  EXPECT_EQ(b->arm().results().back().status.request_id, track);
}

TEST_F(SimTest, ASecondRequestWhileTrackingIsBusyAndInvalidOnesAreInvalid) {
  const std::uint8_t track = b->arm().request(Command::track);
  ASSERT_TRUE(wait_results(1, 200));
  const hal::MonoNs t = b->clock().now_ns();
  const std::uint8_t loc = b->arm().request(Command::locate);
  b->run_for(2);
  ASSERT_NE(b->arm().first_echo(loc, t), nullptr);
  EXPECT_EQ(b->arm().first_echo(loc, t)->status.state, RequestState::busy);
  EXPECT_TRUE(b->daemon().request_running());
  const std::size_t n = b->arm().results().size();
  ASSERT_TRUE(wait_results(n + 2, 200)) << "TRACK goes on";
  EXPECT_EQ(b->arm().results().back().status.request_id, track);
  b->arm().request(Command::cancel);
  b->run_for(5);
  // Invalid: LEARN into slot 0, a class beyond the slots, an empty slot.
  for (auto [cmd, cls] : {std::pair{Command::learn, 0}, std::pair{Command::locate, 9}, std::pair{Command::locate, 3}}) {
    const hal::MonoNs t1 = b->clock().now_ns();
    const std::uint8_t id = b->arm().request(cmd, FrameSel::camera, static_cast<std::uint8_t>(cls));
    b->run_for(2);
    ASSERT_NE(b->arm().first_echo(id, t1), nullptr);
    EXPECT_EQ(b->arm().first_echo(id, t1)->status.state, RequestState::invalid);
  }
  EXPECT_FALSE(b->daemon().request_running());
}

TEST_F(SimTest, ControllerSilenceIsAFaultAndStopsTrack) {
  b->arm().request(Command::track);
  ASSERT_TRUE(wait_results(2, 200));
  b->arm().set_alive(false);
  const hal::MonoNs silent = b->clock().now_ns();
  b->run_until([&] { return !b->daemon().request_running(); }, 600);
  EXPECT_FALSE(b->daemon().request_running());
  const hal::MonoNs stopped = b->clock().now_ns();
  EXPECT_LE(stopped - silent, 400 * kMs) << "lost after 300 ms without AC_Alive (+ the last period)";
  EXPECT_GE(stopped - silent, 200 * kMs);
  EXPECT_TRUE(b->daemon().faults() & protocol::fault::controller_lost);
  EXPECT_EQ(b->daemon().module_state(), ModuleState::degraded);
  b->run_for(2);
  EXPECT_EQ(last_status().state, RequestState::cancelled);
  EXPECT_TRUE(last_status().faults & protocol::fault::controller_lost);
  const std::uint64_t frames = b->arm().data_frames();
  b->run_for(300);
  EXPECT_EQ(b->arm().data_frames(), frames) << "no streaming without a controller";
  EXPECT_EQ(b->daemon().stats().controller_losses, 1u);
  // It comes back: READY again, requests work.
  b->arm().set_alive(true);
  b->run_for(150);
  EXPECT_EQ(b->daemon().module_state(), ModuleState::ready);
  EXPECT_FALSE(b->daemon().faults() & protocol::fault::controller_lost);
}

TEST_F(SimTest, DepthSourceFaultIsSensorFault) {
  const std::uint8_t id = b->arm().request(Command::locate, FrameSel::camera, 0, SelectMode::nearest, 1000);
  b->depth().fail(Errc::no_device);  // unplugged before the next frame
  b->run_for(10);
  EXPECT_FALSE(b->daemon().request_running());
  EXPECT_EQ(b->daemon().request_state(), RequestState::sensor_fault);
  EXPECT_EQ(b->daemon().module_state(), ModuleState::fault);
  EXPECT_TRUE(last_status().faults & protocol::fault::depth_sensor);
  EXPECT_EQ(last_status().request_id, id);
  EXPECT_EQ(last_status().state, RequestState::sensor_fault);
  EXPECT_TRUE(b->arm().results().empty());
  // New requests are refused while it lasts.
  const hal::MonoNs t = b->clock().now_ns();
  const std::uint8_t id2 = b->arm().request(Command::locate);
  b->run_for(2);
  ASSERT_NE(b->arm().first_echo(id2, t), nullptr);
  EXPECT_EQ(b->arm().first_echo(id2, t)->status.state, RequestState::sensor_fault);
  // The device returns.
  b->depth().heal();
  b->run_for(100);
  EXPECT_EQ(b->daemon().module_state(), ModuleState::ready);
  b->arm().request(Command::locate);
  EXPECT_TRUE(wait_results(1, 200));
}

TEST_F(SimTest, DepthStallIsSensorFaultAfterTheFrameTimeout) {
  b->depth().stall();
  const hal::MonoNs t = b->clock().now_ns();
  b->run_until([&] { return b->daemon().module_state() == ModuleState::fault; }, 1000);
  EXPECT_EQ(b->daemon().module_state(), ModuleState::fault);
  const hal::MonoNs dt = b->clock().now_ns() - t;
  EXPECT_GE(dt, 450 * kMs);  // 500 ms after the last frame (which came up to 33 ms before)
  EXPECT_LE(dt, 510 * kMs);
  b->depth().heal();
  b->run_for(100);
  EXPECT_EQ(b->daemon().module_state(), ModuleState::ready);
}

TEST_F(SimTest, EstopStopsTrackAtOnceAndRefusesRequests) {
  b->arm().request(Command::track);
  ASSERT_TRUE(wait_results(2, 200));
  const hal::MonoNs at = b->clock().now_ns() + 3 * kMs;
  ASSERT_TRUE(b->gpio().schedule("SQ_ESTOP", true, at).ok());
  b->run_until([&] { return b->clock().now_ns() > at; }, 10);
  // The step that saw the edge ended the request: no data frame after it.
  EXPECT_FALSE(b->daemon().request_running());
  EXPECT_EQ(b->daemon().request_state(), RequestState::estop);
  const std::uint64_t frames = b->arm().data_frames();
  b->run_for(200);
  EXPECT_EQ(b->arm().data_frames(), frames);
  EXPECT_TRUE(last_status().faults & protocol::fault::estop);
  EXPECT_EQ(last_status().module, ModuleState::degraded);
  const hal::MonoNs t = b->clock().now_ns();
  const std::uint8_t id = b->arm().request(Command::locate);
  b->run_for(2);
  ASSERT_NE(b->arm().first_echo(id, t), nullptr);
  EXPECT_EQ(b->arm().first_echo(id, t)->status.state, RequestState::estop);
  // Released: requests work again.
  ASSERT_TRUE(b->gpio().schedule("SQ_ESTOP", false, b->clock().now_ns() + kMs).ok());
  b->run_for(5);
  EXPECT_EQ(b->daemon().module_state(), ModuleState::ready);
  const std::size_t n = b->arm().results().size();
  b->arm().request(Command::locate);
  EXPECT_TRUE(wait_results(n + 1, 200));
}

TEST_F(SimTest, ArmReportedEstopStopsTrack) {
  b->arm().request(Command::track);
  ASSERT_TRUE(wait_results(1, 200));
  b->arm().set_arm_state(protocol::ArmState::estop);
  b->run_for(110);  // the next AC_Alive carries it
  EXPECT_FALSE(b->daemon().request_running());
  EXPECT_EQ(b->daemon().request_state(), RequestState::estop);
}

TEST_F(SimTest, LearnStoresAModelSlotThatLocateThenSelects) {
  const std::uint8_t id = b->arm().request(Command::learn, FrameSel::camera, 2, SelectMode::largest);
  ASSERT_TRUE(wait_results(1, 500));
  const auto learnt = b->arm().results().front();
  EXPECT_EQ(learnt.status.request_id, id);
  EXPECT_EQ(learnt.status.object_class, 2) << "class 2 confirms the slot was stored";
  // Persisted: a fresh store reads it back.
  ModelStore again(b->config().models_path, b->config().model_slots);
  const Status loaded = again.load();
  ASSERT_TRUE(loaded.ok()) << loaded.message().c_str();
  ASSERT_TRUE(again.slot(2).used);
  EXPECT_TRUE(matches(again.slot(2), learnt.result.semi_axes, 0.01));
  // LOCATE by class 2 (nearest among matches) finds the box, not the nearer can.
  b->arm().request(Command::locate, FrameSel::camera, 2, SelectMode::nearest);
  ASSERT_TRUE(wait_results(2, 500));
  const auto& found = b->arm().results()[1];
  EXPECT_EQ(found.status.object_class, 2);
  EXPECT_EQ(b->nearest_truth(b->to_camera(found.result, FrameSel::camera).t), 1);
}

TEST_F(SimTest, NoMatchingObjectEndsNoTargetAtTheDeadline) {
  Model tiny;
  tiny.semi_axes = Vec3d(0.3, 0.3, 0.3);  // nothing on the table is this big
  ASSERT_TRUE(b->models().store(4, tiny).ok());
  const hal::MonoNs t = b->clock().now_ns();
  b->arm().request(Command::locate, FrameSel::camera, 4, SelectMode::nearest, 200);
  b->run_for(2);
  b->run_until([&] { return !b->daemon().request_running(); }, 400);
  EXPECT_EQ(b->daemon().request_state(), RequestState::no_target);
  EXPECT_NEAR(static_cast<double>(b->clock().now_ns() - t), 200.0 * kMs, 2.0 * kMs);
  EXPECT_TRUE(b->arm().results().empty());
  EXPECT_GE(b->daemon().stats().frames_analysed, 5u);
}

TEST(SimUp, TheSupportPlanesUpIsTheBasesZThroughTheExtrinsics) {
  SimBoard b{SimOptions{}};
  const scene::SceneOptions o = scene_options(b.config());
  EXPECT_DOUBLE_EQ(o.max_tilt_deg, 25.0);
  // The demo table's normal, in the camera frame, is the base's z.
  EXPECT_NEAR((o.up_hint - demo_scene().table.n).norm(), 0.0, 1e-9);
}

// The rendered frame replaced by test::ramp_with_a_block (41 degrees from level in the
// base frame, 69 from the camera's -y).
void ramp_with_a_block(synth::DepthFrame& f, const synth::KinectModel& cam) {
  for (int v = 0; v < f.height; ++v)
    for (int u = 0; u < f.width; ++u)
      f.depth[static_cast<std::size_t>(v) * static_cast<std::size_t>(f.width) + static_cast<std::size_t>(u)] =
          test::ramp_with_a_block(u, v, cam.fx, cam.fy, cam.cx, cam.cy);
}

/// On a started board: a LOCATE (camera frame, nearest, 300 ms deadline) run until it
/// ends, and 50 ms more.
void locate_nearest_until_it_ends(SimBoard& b) {
  b.run_for(250);
  b.arm().request(Command::locate, FrameSel::camera, 0, SelectMode::nearest, 300);
  b.run_for(2);
  b.run_until([&] { return !b.daemon().request_running(); }, 500);
  b.run_for(50);
}

TEST(SimUp, ASteepRampWithABlockIsNoSupportAndNothingReachesTheBus) {
  // Within 25 degrees of the base's z only planes cutting the ramp and the block fit, and
  // the camera sees the ramp through them (SceneOptions::max_see_through): no support, no
  // target. Around the camera's -y (75 degrees) the ramp itself passes for a table.
  for (bool from_base : {true, false}) {
    SCOPED_TRACE(from_base ? "up = base" : "up = camera");
    SimOptions so;
    so.edit_depth = ramp_with_a_block;
    so.up_from_base = from_base;
    SimBoard b(so);
    ASSERT_TRUE(b.start().ok());
    locate_nearest_until_it_ends(b);
    if (from_base) {
      EXPECT_EQ(b.daemon().request_state(), RequestState::no_target);
      EXPECT_TRUE(b.arm().results().empty());
    } else {
      // The ramp is 69 degrees from the camera's -y: a support around it, and the
      // block an object on it (what a known "up" is for).
      EXPECT_EQ(b.daemon().request_state(), RequestState::result_ready);
      EXPECT_FALSE(b.arm().results().empty());
    }
  }
}

// The depth range of the object nearest the camera in the demo's rendered frame (the
// probe board's hook measures it), and the near limit the next board's "sensor" has.
float g_nearest_lo = 0.0f, g_nearest_hi = 0.0f, g_near_limit = 0.0f;

void measure_the_nearest_object(synth::DepthFrame& f, const synth::KinectModel&) {
  float lo[16], hi[16];
  std::fill(std::begin(lo), std::end(lo), 1e9f);
  std::fill(std::begin(hi), std::end(hi), 0.0f);
  for (std::size_t i = 0; i < f.depth.size(); ++i) {
    const int k = f.label[i] - synth::object_label(0);
    if (k < 0 || k >= 16 || !(f.depth[i] > 0.0f)) continue;
    lo[k] = std::min(lo[k], f.depth[i]);
    hi[k] = std::max(hi[k], f.depth[i]);
  }
  const auto k = std::min_element(std::begin(lo), std::end(lo)) - std::begin(lo);
  g_nearest_lo = lo[k];
  g_nearest_hi = hi[k];
}

/// Nothing nearer than g_near_limit reads, as nothing nearer than a Kinect's near limit.
void blind_nearer_than_the_limit(synth::DepthFrame& f, const synth::KinectModel&) {
  for (float& z : f.depth)
    if (z > 0.0f && z < g_near_limit) z = 0.0f;
}

TEST(SimNearLimit, ATargetCutByTheSensorsNearLimitIsNotSent) {
  {
    SimOptions so;
    so.edit_depth = measure_the_nearest_object;
    SimBoard probe(so);
  }
  ASSERT_GT(g_nearest_hi, g_nearest_lo + 0.04f);
  // The sensor sees only the far half of the nearest object: what it sees is a fragment
  // (the nearest still), and its fit is not the object's pose.
  g_near_limit = 0.5f * (g_nearest_lo + g_nearest_hi);
  for (const double limit : {static_cast<double>(g_near_limit), 0.0}) {
    SCOPED_TRACE(limit > 0.0 ? "near_limit_m at the cut" : "near_limit_m = 0 (no limit)");
    SimOptions so;
    so.edit_depth = blind_nearer_than_the_limit;
    so.config.near_limit_m = limit;
    SimBoard b(so);
    ASSERT_TRUE(b.start().ok());
    locate_nearest_until_it_ends(b);
    if (limit > 0.0) {
      EXPECT_EQ(b.daemon().request_state(), RequestState::no_target);
      EXPECT_TRUE(b.arm().results().empty());
      EXPECT_GT(b.daemon().stats().results_too_near, 0u);
    } else {
      // Without the limit the same frame's target, the fragment, is sent.
      EXPECT_EQ(b.daemon().request_state(), RequestState::result_ready);
      EXPECT_FALSE(b.arm().results().empty());
      EXPECT_EQ(b.daemon().stats().results_too_near, 0u);
    }
  }
}

TEST_F(SimTest, ClearFaultsRestartsAFailedDepthSource) {
  b->depth().fail(Errc::io);
  b->run_for(5);
  ASSERT_EQ(b->daemon().module_state(), ModuleState::fault);
  b->depth().heal();
  const hal::MonoNs t = b->clock().now_ns();
  const std::uint8_t id = b->arm().request(Command::clear_faults);
  b->run_for(2);
  ASSERT_NE(b->arm().first_echo(id, t), nullptr);
  EXPECT_EQ(b->arm().first_echo(id, t)->status.state, RequestState::accepted);
  b->run_for(100);
  EXPECT_EQ(b->daemon().module_state(), ModuleState::ready);
  EXPECT_EQ(last_status().state, RequestState::idle);
}

TEST_F(SimTest, ClearFaultsDuringATrackKeepsReportingTheTrack) {
  // Found by the daemon fuzz target (tests/fuzz/regressions/daemon): CLEAR_FAULTS does
  // not stop a running TRACK, so after its ack the status must say IN_PROGRESS for the
  // TRACK again, not IDLE while the TRACK's commits go on.
  const std::uint8_t track = b->arm().request(Command::track);
  ASSERT_TRUE(wait_results(1, 200));
  const hal::MonoNs t = b->clock().now_ns();
  const std::uint8_t clear = b->arm().request(Command::clear_faults);
  b->run_for(2);
  ASSERT_NE(b->arm().first_echo(clear, t), nullptr);
  EXPECT_EQ(b->arm().first_echo(clear, t)->status.state, RequestState::accepted);
  EXPECT_TRUE(b->daemon().request_running());
  EXPECT_EQ(b->daemon().request_state(), RequestState::in_progress);
  b->arm().clear();
  b->run_for(300);
  ASSERT_FALSE(b->arm().statuses().empty());
  for (const StatusRecord& s : b->arm().statuses()) {
    EXPECT_EQ(s.status.request_id, track);
    EXPECT_TRUE(s.status.state == RequestState::in_progress || s.status.state == RequestState::result_ready);
  }
  EXPECT_FALSE(b->arm().results().empty()) << "the TRACK goes on";
}

TEST_F(SimTest, CyclicStatusEvery100msCommitsNothing) {
  b->arm().clear();
  b->run_for(1000);
  const auto& st = b->arm().statuses();
  ASSERT_GE(st.size(), 10u);
  ASSERT_LE(st.size(), 11u);
  for (std::size_t i = 1; i < st.size(); ++i) {
    EXPECT_EQ(st[i].at_ns - st[i - 1].at_ns, 100 * kMs);
    EXPECT_EQ(st[i].status.result_tag, 0);
  }
  EXPECT_EQ(b->arm().rx_stats().rejected(), 0u);
}

TEST(SimBoardTableScene, LocateOnRandomTableScenesFindsARealObject) {
  // Rendered multi-object scenes (touching, occluding): the committed object is one of
  // the scene's, centre within 2 cm (the scene pipeline's segmentation decides).
  int found = 0;
  for (std::uint64_t seed : {3u, 5u, 8u}) {
    SimOptions o;
    o.table_scene = true;
    o.seed = seed;
    SimBoard b(o);
    ASSERT_TRUE(b.start().ok());
    b.run_for(250);
    b.arm().request(Command::locate);
    if (!b.run_until([&] { return !b.arm().results().empty(); }, 1000)) continue;
    const Superquadric got = b.to_camera(b.arm().results().front().result, FrameSel::camera);
    const int k = b.nearest_truth(got.t);
    ASSERT_GE(k, 0);
    EXPECT_LT((b.scene().objects[static_cast<std::size_t>(k)].t - got.t).norm(), 0.02) << "seed " << seed;
    ++found;
  }
  EXPECT_GE(found, 2);
}

}  // namespace
}  // namespace sqpose::app::sim
