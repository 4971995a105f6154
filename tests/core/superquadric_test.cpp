// SPDX-License-Identifier: BSD-3-Clause
// The superquadric model: F on the surface, volume against closed forms and Monte Carlo,
// radial distance.
#include "sqpose/core/superquadric/superquadric.hpp"

#include <gtest/gtest.h>

#include <random>
#include <vector>

#include "test_clouds.hpp"

namespace sqpose {
namespace {

TEST(Superquadric, SurfacePointsHaveFEqualToOne) {
  const Superquadric sq = test::example_superquadric();
  for (double eta = -1.5; eta <= 1.5; eta += 0.3)
    for (double om = -3.0; om <= 3.0; om += 0.5)
      EXPECT_NEAR(sq.inside_outside(sq.surface_point(eta, om)), 1.0, 1e-9);
  EXPECT_LT(sq.inside_outside(sq.t), 1e-12);
  EXPECT_TRUE(sq.contains(sq.t));
  EXPECT_FALSE(sq.contains(sq.t + sq.R.col(2) * 0.081));
  EXPECT_TRUE(sq.contains(sq.t + sq.R.col(2) * 0.079));
}

TEST(Superquadric, VolumeMatchesClosedFormsAndMonteCarlo) {
  Superquadric ell;
  ell.a = Vec3d(1, 2, 3);
  EXPECT_NEAR(ell.volume(), 4.0 / 3.0 * M_PI * 6.0, 1e-9);
  Superquadric box = ell;
  box.e1 = box.e2 = 1e-3;  // nearly a box: 8 a1 a2 a3
  EXPECT_NEAR(box.volume() / 48.0, 1.0, 1e-2);
  Superquadric cyl = ell;
  cyl.e1 = 1e-3;  // nearly a cylinder: 2 pi a1 a2 a3
  EXPECT_NEAR(cyl.volume() / (2 * M_PI * 6.0), 1.0, 1e-2);

  const Superquadric sq = test::example_superquadric();
  std::mt19937 g(1);
  const double r = sq.a.maxCoeff();
  std::uniform_real_distribution<double> u(-r, r);
  int inside = 0;
  const int n = 400000;
  for (int i = 0; i < n; ++i) inside += sq.contains(sq.t + Vec3d(u(g), u(g), u(g)));
  const double mc = inside * std::pow(2 * r, 3) / n;
  EXPECT_NEAR(sq.volume() / mc, 1.0, 0.02);
}

TEST(Superquadric, RadialDistanceIsZeroOnTheSurfaceAndGrowsOutside) {
  const Superquadric sq = test::example_superquadric();
  const Vec3d s = sq.surface_point(0.3, 1.0);
  EXPECT_NEAR(sq.radial_distance(s), 0.0, 1e-9);
  const Vec3d out = sq.t + (s - sq.t) * 1.5;
  EXPECT_NEAR(sq.radial_distance(out), 0.5 * (s - sq.t).norm(), 1e-9);
  EXPECT_GT(sq.radial_distance(sq.t), 0.0);
}

TEST(Superquadric, SampleSurfaceFillsTheSpan) {
  const Superquadric sq = test::example_superquadric();
  std::vector<Vec3f> pts(12 * 24);
  sq.sample_surface(pts, 12, 24);
  for (const auto& p : pts) EXPECT_NEAR(sq.inside_outside(p.cast<double>()), 1.0, 1e-4);
}

}  // namespace
}  // namespace sqpose
