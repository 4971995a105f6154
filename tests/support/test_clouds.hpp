// SPDX-License-Identifier: BSD-3-Clause
// Small deterministic clouds for core tests (the Kinect-like renderer is in tools/synth).
#pragma once

#include <Eigen/Geometry>
#include <cmath>
#include <random>
#include <vector>

#include "sqpose/core/superquadric/superquadric.hpp"

namespace sqpose::test {

inline Superquadric example_superquadric() {
  Superquadric sq;
  sq.a = Vec3d(0.04, 0.03, 0.08);
  sq.e1 = 0.4;
  sq.e2 = 0.8;
  sq.R = Eigen::AngleAxisd(0.6, Vec3d(1, 2, 0.5).normalized()).toRotationMatrix();
  sq.t = Vec3d(0.05, -0.02, 0.9);
  return sq;
}

/// Points on the surface of sq, uniformly in the (eta, omega) angles, with Gaussian
/// noise sigma. With view_dir set, only points whose outward normal faces -view_dir
/// (a single view from a camera looking along view_dir) are kept.
inline std::vector<Vec3f> sample_cloud(const Superquadric& sq, int n, double sigma, unsigned seed,
                                       const Vec3d* view_dir = nullptr) {
  std::mt19937 g(seed);
  std::uniform_real_distribution<double> ue(-M_PI / 2, M_PI / 2), uo(-M_PI, M_PI);
  std::normal_distribution<double> noise(0.0, sigma);
  std::vector<Vec3f> out;
  int guard = 0;
  while (static_cast<int>(out.size()) < n && guard++ < 100 * n) {
    const double eta = ue(g), om = uo(g);
    const Vec3d p = sq.surface_point(eta, om);
    if (view_dir) {
      // Outward normal by finite differences of F.
      const double h = 1e-6;
      const double f0 = sq.inside_outside(p);
      Vec3d grad;
      for (int k = 0; k < 3; ++k) {
        Vec3d q = p;
        q[k] += h;
        grad[k] = (sq.inside_outside(q) - f0) / h;
      }
      if (!(grad.dot(*view_dir) < 0)) continue;
    }
    out.push_back((p + Vec3d(noise(g), noise(g), noise(g))).cast<float>());
  }
  return out;
}

}  // namespace sqpose::test
