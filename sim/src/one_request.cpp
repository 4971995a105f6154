// SPDX-License-Identifier: BSD-3-Clause
// sqposed-sim's main job: one request from the simulated arm, the decoded answer printed
// beside the truth (see sqposed_sim.hpp).
#include <cstdio>
#include <numbers>

#include "sqposed_sim.hpp"
#include "sqpose/synth/metrics.hpp"

namespace sqpose::app::sim {
namespace {

const char* frame_name(protocol::FrameSel f) { return f == protocol::FrameSel::robot_base ? "ROBOT_BASE" : "CAMERA"; }

const char* select_name(protocol::SelectMode m) {
  if (m == protocol::SelectMode::nearest) return "nearest";
  return m == protocol::SelectMode::largest ? "largest" : "most confident";
}

void print_row(const char* name, const Vec3d& got, const Vec3d& truth, double scale, const char* unit) {
  std::printf("  %-16s %9.1f %9.1f %9.1f   %9.1f %9.1f %9.1f   %s\n", name, got.x() * scale, got.y() * scale,
              got.z() * scale, truth.x() * scale, truth.y() * scale, truth.z() * scale, unit);
}

/// The truth object the select mode designates: the largest (by the product of its
/// semi-axes) for `largest`, else the nearest to the camera.
int designated_object(const synth::Scene& scene, protocol::SelectMode select) {
  int expected = -1;
  double best = 0;
  for (std::size_t i = 0; i < scene.objects.size(); ++i) {
    const Superquadric& s = scene.objects[i];
    const double score = select == protocol::SelectMode::largest ? s.a.prod() : -s.t.norm();
    if (expected < 0 || score > best) {
      expected = static_cast<int>(i);
      best = score;
    }
  }
  return expected;
}

/// The committed result beside the truth object nearest to it, the errors, the analysis's
/// stage times and the bus counters. \return the verdict (see run_one_request).
int report_result(SimBoard& b, const SimArgs& a, const protocol::CommittedResult& r) {
  // Truth: the object the daemon should have chosen.
  const Superquadric got_cam = b.to_camera(r.result, a.frame);
  const int k = b.nearest_truth(got_cam.t);
  const Superquadric& truth_cam = b.scene().objects[static_cast<std::size_t>(k)];
  Superquadric truth = truth_cam;
  if (a.frame == protocol::FrameSel::robot_base) {
    truth.R = b.config().base_R_camera * truth_cam.R;
    truth.t = b.config().base_R_camera * truth_cam.t + b.config().base_t_camera;
  }
  const int expected = designated_object(b.scene(), a.select);
  const double deg = 180.0 / std::numbers::pi;
  std::printf("\n  %-16s %29s   %29s\n", frame_name(a.frame), "decoded from CAN", "truth (scene object)");
  print_row("position", r.result.position, truth.t, 1000.0, "mm");
  print_row("roll pitch yaw", r.result.rpy, protocol::rpy_from_matrix(truth.R), deg, "deg");
  print_row("semi-axes", r.result.semi_axes, truth.a, 1000.0, "mm");
  std::printf("  %-16s %9.2f %9.2f %9s   %9.2f %9.2f\n", "e1 e2", r.result.e1, r.result.e2, "", truth.e1, truth.e2);
  const eval::ObjectError e = eval::evaluate(got_cam, truth_cam);
  std::printf("\n  object %d of %zu (%s: object %d); centre error %.1f mm, principal axis %.1f deg, "
              "volume IoU %.2f, fit RMS %.1f mm\n",
              k, b.scene().objects.size(), a.select == protocol::SelectMode::largest ? "largest" : "nearest", expected,
              e.centroid_m * 1000.0, e.axis_deg, e.iou, r.result.fit_rms * 1000.0);
  std::printf("  (the semi-axes and angles of a superquadric are defined up to its symmetries: compare\n"
              "   the centre, the principal axis and the IoU)\n");
  const StageTimes& st = b.daemon().last_stage_times();
  std::printf("  analysis of the frame (host wall time): convert %.1f, plane %.1f, segment %.1f, fit %.1f, "
              "select %.1f, send %.2f ms: %.1f ms\n",
              st.convert_ms, st.plane_ms, st.segment_ms, st.fit_ms, st.select_ms, st.send_ms, st.total_ms());
  const auto& pm = b.daemon().rx_stats();
  const auto& ac = b.arm().rx_stats();
  std::printf("  bus: PM accepted %llu, rejected %llu; arm accepted %llu, rejected %llu; %zu results committed\n",
              static_cast<unsigned long long>(pm.accepted), static_cast<unsigned long long>(pm.rejected()),
              static_cast<unsigned long long>(ac.accepted), static_cast<unsigned long long>(ac.rejected()),
              b.arm().results().size());
  if (k != expected && a.select != protocol::SelectMode::most_confident) {
    std::printf("the committed object is not the one the select mode designates\n");
    return 1;
  }
  if (e.centroid_m > 0.02) {
    std::printf("the centre is off by more than 20 mm\n");
    return 1;
  }
  return 0;
}

}  // namespace

int run_one_request(SimBoard& b, const SimArgs& a) {
  const protocol::ModuleState before = b.daemon().module_state();
  const std::uint8_t id = b.arm().request(a.command, a.frame, a.command == protocol::Command::learn ? 1 : 0, a.select);
  const hal::MonoNs t0 = b.clock().now_ns();
  b.run_for(2);  // the request reaches the daemon, the ack the arm
  b.run_until([&] { return !b.arm().results().empty() || !b.daemon().request_running(); }, 3000);
  b.run_for(a.command == protocol::Command::track ? 200 : 5);  // TRACK: a few more results
  const bool done = !b.arm().results().empty();
  const auto* ack = b.arm().first_echo(id, t0);
  // "sqposed VERSION --board sim": the daemon's version, as the simulated board always said.
  std::printf("sqposed %s --board sim: a simulated Kinect v1 view of %zu objects on a table; the simulated arm\n"
              "controller on an in-memory CAN bus (base 0x%03X); simulated time.\n",
              SQPOSE_VERSION, b.scene().objects.size(), b.config().ids.base);
  std::printf("module %s; arm -> %s, request %u, frame %s, select %s\n", protocol::to_string(before),
              protocol::to_string(a.command), id, frame_name(a.frame), select_name(a.select));
  if (!ack) {
    std::printf("no acknowledgement received\n");
    return 1;
  }
  std::printf("PM ack: %s after %.0f ms\n", protocol::to_string(ack->status.state), (ack->at_ns - t0) * 1e-6);
  if (!done || b.arm().results().empty()) {
    std::printf("no committed result: request state %s, module %s, faults 0x%X\n",
                protocol::to_string(b.daemon().request_state()), protocol::to_string(b.daemon().module_state()),
                b.daemon().faults());
    return 1;
  }
  const protocol::CommittedResult& r = b.arm().results().front();
  std::printf("PM result: committed tag %u after %.0f ms (result age %u ms), confidence %.1f %%, %u objects seen, "
              "%u points\n",
              r.tag, (r.commit_ns - t0) * 1e-6, r.status.age_4ms * 4u, r.status.confidence * 0.5,
              r.result.objects_seen, r.result.points_used);
  return report_result(b, a, r);
}

}  // namespace sqpose::app::sim
