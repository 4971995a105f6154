// SPDX-License-Identifier: BSD-3-Clause
// Rendered test frames for the scene tests: a table seen at 45 degrees with objects on it.
#pragma once

#include <cmath>
#include <vector>

#include <Eigen/Geometry>

#include "sqpose/core/scene/scene.hpp"
#include "sqpose/synth/kinect.hpp"

namespace sqpose::test {

/// Depth (m; 0 = none) at pixel (u, v) of a camera (fx, fy, cx, cy) that sees only a
/// ramp through (0, 0, 1 m), 41 degrees off level for an "up" 45 degrees below the optical
/// axis (the 45-degree table rolled 60 degrees about the optical axis; 69 degrees from the
/// camera's -y), with a block 6 cm in front of it around the image centre: a surface
/// nothing stands on.
inline Vec3d ramp_normal() {
  const double s = std::sqrt(0.5), b = 60.0 * 3.14159265358979 / 180.0;
  return {std::sin(b) * s, -std::cos(b) * s, -s};
}
inline float ramp_with_a_block(int u, int v, double fx, double fy, double cx, double cy) {
  const Vec3d n = ramp_normal();
  const double d = -n.dot(Vec3d(0, 0, 1.0));
  const double t = -d / n.dot(Vec3d((u - cx) / fx, (v - cy) / fy, 1.0));
  float z = t > 0.4 && t < 4.0 ? static_cast<float>(t) : 0.0f;
  if (z > 0.0f && std::abs(u - 320) < 40 && std::abs(v - 240) < 40) z -= 0.06f;
  return z;
}

inline scene::Intrinsics intrinsics_of(const synth::KinectModel& m) { return {m.fx, m.fy, m.cx, m.cy}; }

/// The table plane of a camera looking down at `elevation_deg`, through (0, 0, dist).
inline synth::Plane table_plane(double elevation_deg = 45.0, double dist = 1.0) {
  const double el = elevation_deg * 3.14159265358979 / 180.0;
  const Vec3d n(0.0, -std::cos(el), -std::sin(el));
  return {n, -n.dot(Vec3d(0, 0, dist))};
}

/// A box-like superquadric standing on `table` with its foot at `foot` (on the table).
inline Superquadric standing(const synth::Plane& table, const Vec3d& foot, const Vec3d& a,
                             double e1 = 0.2, double e2 = 0.3) {
  Superquadric s;
  s.a = a;
  s.e1 = e1;
  s.e2 = e2;
  const Vec3d z = table.n, x = (Vec3d::UnitX() - z.x() * z).normalized();
  s.R.col(0) = x;
  s.R.col(1) = z.cross(x);
  s.R.col(2) = z;
  s.t = foot + a.z() * z;
  return s;
}

/// Two objects a metre away on a 45-degree table: a box and a cylinder.
inline synth::Scene two_objects() {
  synth::Scene sc;
  sc.table = table_plane();
  const Vec3d c(0, 0, 1.0);
  const Vec3d h = (Vec3d::UnitX() - sc.table.n.x() * sc.table.n).normalized();
  sc.objects.push_back(standing(sc.table, c - 0.12 * h, Vec3d(0.04, 0.05, 0.08)));
  sc.objects.push_back(standing(sc.table, c + 0.12 * h, Vec3d(0.035, 0.035, 0.06), 0.1, 1.0));
  return sc;
}

/// A camera with no noise, quantisation, flying pixels or dropouts: no specks but a
/// test's own.
inline synth::KinectModel ideal_camera() {
  synth::KinectModel cam;
  cam.sigma_k = 0.0;
  cam.disparity_step = 0.0;
  cam.flying_pixels = false;
  cam.grazing_dropout = false;
  return cam;
}

/// A box standing on a 45-degree table a metre away, on the ideal camera.
inline synth::Scene one_box() {
  synth::Scene sc;
  sc.table = table_plane();
  sc.objects.push_back(standing(sc.table, Vec3d(0, 0, 1.0), Vec3d(0.08, 0.08, 0.1), 0.2, 0.2));
  return sc;
}

/// The frame of one_box() with a 40 x 40 pixel patch around the image of the box's centre
/// pushed 3 cm back: a depth step the clusters do not cross, wider than the crease test's
/// reach, the patch still inside the box. Its pixels in `patch` (row-major indices).
inline synth::DepthFrame box_with_sunken_patch(const synth::KinectModel& cam, std::vector<std::size_t>& patch) {
  const synth::Scene sc = one_box();
  synth::DepthFrame f = synth::render(sc, cam, 7);
  const Vec3d& c = sc.objects[0].t;
  const int uc = static_cast<int>(cam.fx * c.x() / c.z() + cam.cx), vc = static_cast<int>(cam.fy * c.y() / c.z() + cam.cy);
  patch.clear();
  for (int v = vc - 20; v < vc + 20; ++v)
    for (int u = uc - 20; u < uc + 20; ++u) {
      f.depth[f.index(u, v)] += 0.03f;
      patch.push_back(f.index(u, v));
    }
  return f;
}

}  // namespace sqpose::test
