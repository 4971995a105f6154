// SPDX-License-Identifier: BSD-3-Clause
// The support function against a brute-force maximum over the sampled surface, and the
// plane gap's gradient against central differences in the fits' tangent space.
#include "sqpose/core/fit/support_plane.hpp"

#include <gtest/gtest.h>

#include <Eigen/Geometry>
#include <limits>
#include <random>
#include <vector>

#include "sqpose/core/math/dual.hpp"

namespace sqpose {
namespace {

Superquadric random_superquadric(std::mt19937& g) {
  std::uniform_real_distribution<double> size(0.02, 0.2), e(0.1, 1.0), ang(-3.0, 3.0), pos(-0.5, 0.5);
  Superquadric sq;
  sq.a = Vec3d(size(g), size(g), size(g));
  sq.e1 = e(g);
  sq.e2 = e(g);
  sq.R = (Eigen::AngleAxisd(ang(g), Vec3d::UnitZ()) * Eigen::AngleAxisd(ang(g), Vec3d::UnitY()) *
          Eigen::AngleAxisd(ang(g), Vec3d::UnitX())).toRotationMatrix();
  sq.t = Vec3d(pos(g), pos(g), 1.0 + pos(g));
  return sq;
}

TEST(SupportPlane, SupportFunctionIsTheMaximumOverTheSurface) {
  std::mt19937 g(11);
  std::normal_distribution<double> n(0.0, 1.0);
  std::vector<Vec3f> surface(250 * 250);
  for (int trial = 0; trial < 12; ++trial) {
    const Superquadric sq = random_superquadric(g);
    sq.sample_surface(surface, 250, 250);
    for (int k = 0; k < 5; ++k) {
      Vec3d dir(n(g), n(g), n(g));
      if (k == 0) dir = sq.R.col(2);  // along an axis: two components vanish
      dir.normalize();
      double best = -1e9;
      for (const Vec3f& p : surface) best = std::max(best, dir.dot(p.cast<double>()));
      const double h = sq.support(dir);
      // The sampled maximum approaches h from below (the grid misses the exact point).
      EXPECT_GE(h, best - 1e-9) << "trial " << trial;
      EXPECT_LT(h - best, 2e-3 * sq.a.maxCoeff()) << "trial " << trial << " e " << sq.e1 << " " << sq.e2;
    }
  }
}

TEST(SupportPlane, GapIsZeroForABoxStandingOnThePlane) {
  Superquadric box;
  box.a = Vec3d(0.05, 0.04, 0.1);
  box.e1 = box.e2 = 0.1;
  box.t = Vec3d(0.2, -0.1, 0.1 + 0.3);  // bottom face at z = 0.3
  const SupportPlane plane{Vec3d::UnitZ(), -0.3};
  EXPECT_NEAR(support_gap(box, plane), 0.0, 1e-9);
  box.t.z() -= 0.01;
  EXPECT_NEAR(support_gap(box, plane), -0.01, 1e-9);
  // Lying on its side (x axis up): the gap grows by a3 - a1.
  box.R = Eigen::AngleAxisd(M_PI / 2, Vec3d::UnitY()).toRotationMatrix();
  EXPECT_NEAR(support_gap(box, plane), -0.01 + 0.1 - 0.05, 1e-9);
}

// rest_on: a solid that stops short of the plane reaches down to it, one that passes
// below it shrinks onto it, its top kept either way; one that is too far above, too
// tilted, already on it or too far below is left alone.
TEST(SupportPlane, RestOnStretchesOrShrinksASolidOntoThePlaneKeepingItsTop) {
  const SupportPlane plane{Vec3d(0.0, 0.6, 0.8), -0.3};
  const double min_cos = std::cos(20.0 * M_PI / 180.0);
  auto top = [&](const Superquadric& s) { return s.support(plane.normal) + plane.d; };  // highest point
  Superquadric can;
  can.a = Vec3d(0.03, 0.03, 0.06);
  can.e1 = 0.2;
  can.e2 = 1.0;
  // Its axis along the normal, its bottom 8 mm above the plane.
  can.R = Eigen::Quaterniond::FromTwoVectors(Vec3d::UnitZ(), plane.normal).toRotationMatrix();
  can.t = Vec3d(0.1, 0.0, 0.0);
  can.t += (0.06 + 0.008 - plane.height(can.t)) * plane.normal;
  ASSERT_NEAR(support_gap(can, plane), 0.008, 1e-9);
  const double top0 = top(can);
  Superquadric s = can;
  EXPECT_NEAR(rest_on(s, plane, 0.05, min_cos), 0.008, 1e-9);
  EXPECT_NEAR(support_gap(s, plane), 0.0, 1e-9);
  EXPECT_NEAR(top(s), top0, 1e-9) << "the top stays";
  EXPECT_NEAR(s.a.z(), 0.064, 1e-9);
  EXPECT_EQ(s.a.head<2>(), can.a.head<2>());
  EXPECT_EQ(s.R, can.R);
  // Tilted by 10 degrees: still rests on the plane exactly, its top within a millimetre.
  Superquadric tilted = can;
  tilted.R = Eigen::AngleAxisd(10.0 * M_PI / 180.0, Vec3d::UnitX()).toRotationMatrix() * can.R;
  tilted.t += (0.008 - support_gap(tilted, plane)) * plane.normal;
  const double top1 = top(tilted);
  EXPECT_NEAR(rest_on(tilted, plane, 0.05, min_cos), 0.008, 1e-9);
  EXPECT_NEAR(support_gap(tilted, plane), 0.0, 1e-9);
  EXPECT_NEAR(top(tilted), top1, 1e-3);
  // Left alone: tilted by 30 degrees, farther above than max_gap, resting, below.
  Superquadric far = can;
  far.R = Eigen::AngleAxisd(30.0 * M_PI / 180.0, Vec3d::UnitX()).toRotationMatrix() * can.R;
  far.t += (0.008 - support_gap(far, plane)) * plane.normal;
  Superquadric before = far;
  EXPECT_EQ(rest_on(far, plane, 0.05, min_cos), 0.0);
  EXPECT_EQ(far.t, before.t);
  EXPECT_EQ(far.a, before.a);
  far = can;
  EXPECT_EQ(rest_on(far, plane, 0.005, min_cos), 0.0);
  EXPECT_EQ(far.t, can.t);
  far.t -= 0.008 * plane.normal;  // resting
  before = far;
  EXPECT_EQ(rest_on(far, plane, 0.05, min_cos), 0.0);
  EXPECT_EQ(far.a, before.a);
  // Reaching 1 cm through the plane: shrinks onto it, its top kept.
  far.t -= 0.01 * plane.normal;
  EXPECT_NEAR(rest_on(far, plane, 0.05, min_cos), 0.01, 1e-9);
  EXPECT_NEAR(support_gap(far, plane), 0.0, 1e-9);
  EXPECT_NEAR(top(far), top(before) - 0.01, 1e-9);
  EXPECT_NEAR(far.a.z(), 0.055, 1e-9);
  // 8 cm through it: the 6 cm semi-axis would shrink below half of itself: lift_onto's case.
  far = before;
  far.t -= 0.08 * plane.normal;
  const Superquadric deep = far;
  EXPECT_EQ(rest_on(far, plane, 0.05, min_cos), 0.0);
  EXPECT_EQ(far.t, deep.t);
  EXPECT_EQ(far.a, deep.a);
  // Not a number anywhere: left as it is.
  Superquadric bad = can;
  bad.t.x() = std::numeric_limits<double>::quiet_NaN();
  EXPECT_EQ(rest_on(bad, plane, 0.05, min_cos), 0.0);
  EXPECT_EQ(bad.a, can.a);
  bad = can;
  EXPECT_EQ(rest_on(bad, plane, std::numeric_limits<double>::quiet_NaN(), min_cos), 0.0);
  EXPECT_EQ(rest_on(bad, plane, 0.05, std::numeric_limits<double>::quiet_NaN()), 0.0);
  EXPECT_EQ(bad.t, can.t);
  EXPECT_EQ(bad.a, can.a);
}

TEST(SupportPlane, GradientMatchesCentralDifferencesInTheTangentSpace) {
  std::mt19937 g(12);
  const double h = 1e-6;
  for (int trial = 0; trial < 30; ++trial) {
    const Superquadric sq = random_superquadric(g);
    const SupportPlane plane{Vec3d(0.1, -0.9, -0.3).normalized(), 0.4};
    FitGradient grad;
    const double gap = support_gap(sq, plane, grad);
    EXPECT_NEAR(gap, support_gap(sq, plane), 1e-12);
    for (int i = 0; i < 11; ++i) {
      auto moved = [&](double step) {
        Superquadric s = sq;
        if (i < 3) s.a[i] += step;
        else if (i == 3) s.e1 += step;
        else if (i == 4) s.e2 += step;
        else if (i < 8) s.R = sq.R * Eigen::AngleAxisd(step, Vec3d::Unit(i - 5)).toRotationMatrix();
        else s.t[i - 8] += step;
        return support_gap(s, plane);
      };
      const double fd = (moved(h) - moved(-h)) / (2 * h);
      EXPECT_NEAR(grad[i], fd, 1e-5 * std::max(1.0, std::abs(fd))) << "trial " << trial << " param " << i;
    }
  }
}

TEST(Dual, ChainRuleOfTheElementaryFunctions) {
  using D = Dual<2>;
  const D x = D::variable(0.7, 0), y = D::variable(1.3, 1);
  const D f = pow(x, y) / (1.0 + x * y) - exp(log(y) * 2.0);  // x^y / (1 + xy) - y^2
  const double fx = std::pow(0.7, 1.3) * (1.3 / 0.7) / (1 + 0.91) - std::pow(0.7, 1.3) * 1.3 / std::pow(1.91, 2);
  const double fy = std::pow(0.7, 1.3) * std::log(0.7) / 1.91 - std::pow(0.7, 1.3) * 0.7 / std::pow(1.91, 2) - 2.6;
  EXPECT_NEAR(f.v, std::pow(0.7, 1.3) / 1.91 - 1.69, 1e-12);
  EXPECT_NEAR(f.g[0], fx, 1e-12);
  EXPECT_NEAR(f.g[1], fy, 1e-12);
  EXPECT_EQ(abs(D::variable(-2.0, 0)).g[0], -1.0);
  EXPECT_EQ(max(x, 1.0).g[0], 0.0);  // the floor holds: constant
}

}  // namespace
}  // namespace sqpose
