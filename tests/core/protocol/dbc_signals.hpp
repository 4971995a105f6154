// SPDX-License-Identifier: BSD-3-Clause
// A decoded message as the DBC's signals: name -> physical value in the DBC's units (mm,
// deg, %, ms). The DBC check (dbc_vectors.cpp + dbc_check.cjs) compares these with what an
// independent DBC decoder reads from the same bytes.
#pragma once

#include <cstdio>
#include <numbers>
#include <string>
#include <utility>
#include <vector>

#include "sqpose/core/protocol/arm_protocol.hpp"

namespace sqpose::test {

inline std::vector<std::pair<std::string, double>> dbc_signals(const CanFrame& f,
                                                               const protocol::Message& m) {
  using protocol::Kind;
  const double deg = 180.0 / std::numbers::pi;
  std::vector<std::pair<std::string, double>> s;
  auto add = [&](const char* msg, const char* sig, double v) {
    s.emplace_back(std::string(msg) + "_" + sig, v);
  };
  const char* n = "";
  switch (m.kind) {
    case Kind::request: n = "AC_PoseRequest"; break;
    case Kind::alive: n = "AC_Alive"; break;
    case Kind::status: n = "PM_Status"; break;
    case Kind::position: n = "PM_ObjPosition"; break;
    case Kind::orientation: n = "PM_ObjOrientation"; break;
    case Kind::size: n = "PM_ObjSize"; break;
    case Kind::shape: n = "PM_ObjShapeQuality"; break;
  }
  add(n, "Crc", f.data[0]);
  add(n, "Counter", m.counter);
  switch (m.kind) {
    case Kind::request:
      add(n, "RequestId", m.request.request_id);
      add(n, "Command", static_cast<double>(m.request.command));
      add(n, "TargetClass", m.request.target_class);
      add(n, "FrameSel", static_cast<double>(m.request.frame));
      add(n, "SelectMode", static_cast<double>(m.request.select));
      add(n, "TimeoutMs", m.request.timeout_ms);
      break;
    case Kind::alive:
      add(n, "ArmState", static_cast<double>(m.alive.arm_state));
      add(n, "MotionEnabled", m.alive.motion_enabled);
      add(n, "CameraOnArm", m.alive.camera_on_arm);
      break;
    case Kind::status:
      add(n, "ResultTag", m.status.result_tag);
      add(n, "RequestId", m.status.request_id);
      add(n, "RequestState", static_cast<double>(m.status.state));
      add(n, "ModuleState", static_cast<double>(m.status.module));
      add(n, "FaultDepth", (m.status.faults & protocol::fault::depth_sensor) ? 1 : 0);
      add(n, "FaultCamera", (m.status.faults & protocol::fault::camera) ? 1 : 0);
      add(n, "FaultControllerLost", (m.status.faults & protocol::fault::controller_lost) ? 1 : 0);
      add(n, "FaultEstop", (m.status.faults & protocol::fault::estop) ? 1 : 0);
      add(n, "Confidence", m.status.confidence * 0.5);
      add(n, "ObjectClass", m.status.object_class);
      add(n, "ResultAge", m.status.age_4ms * 4.0);
      break;
    case Kind::position:
      add(n, "Tag", m.tag);
      add(n, "X", m.result.position.x() * 1000.0);
      add(n, "Y", m.result.position.y() * 1000.0);
      add(n, "Z", m.result.position.z() * 1000.0);
      break;
    case Kind::orientation:
      add(n, "Tag", m.tag);
      add(n, "Roll", m.result.rpy.x() * deg);
      add(n, "Pitch", m.result.rpy.y() * deg);
      add(n, "Yaw", m.result.rpy.z() * deg);
      break;
    case Kind::size:
      add(n, "Tag", m.tag);
      add(n, "A1", m.result.semi_axes.x() * 1000.0);
      add(n, "A2", m.result.semi_axes.y() * 1000.0);
      add(n, "A3", m.result.semi_axes.z() * 1000.0);
      break;
    case Kind::shape:
      add(n, "Tag", m.tag);
      add(n, "E1", m.result.e1);
      add(n, "E2", m.result.e2);
      add(n, "FitRms", m.result.fit_rms * 1000.0);
      add(n, "ObjectsSeen", m.result.objects_seen);
      add(n, "PointsUsed", m.result.points_used);
      break;
  }
  return s;
}

}  // namespace sqpose::test
