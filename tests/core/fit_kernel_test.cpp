// SPDX-License-Identifier: BSD-3-Clause
// The fits' per-point residuals and their analytic derivatives (the kernels LM runs on)
// against central differences in the fits' tangent space, for each residual: a wrong
// derivative does not stop LM from converging somewhere, so only this test sees it.
#include <gtest/gtest.h>

#include <Eigen/Geometry>
#include <cmath>
#include <memory>
#include <random>
#include <vector>

#include "fit/internal.hpp"

namespace sqpose {
namespace {

// Moves sq by h along tangent direction k (a1 a2 a3 e1 e2 | R <- R Exp(w) | t <- t + dt).
Superquadric moved(Superquadric sq, int k, double h) {
  if (k < 3) sq.a[k] += h;
  else if (k == 3) sq.e1 += h;
  else if (k == 4) sq.e2 += h;
  else if (k < 8) sq.R = sq.R * Eigen::AngleAxisd(h, Vec3d::Unit(k - 5)).toRotationMatrix();
  else sq.t[k - 8] += h;
  return sq;
}

void check_derivatives(Residual residual, double size_exponent, int& checked) {
  std::mt19937 g(5);
  std::uniform_real_distribution<double> size(0.3, 0.9), e(0.25, 1.0), ang(-3.0, 3.0), pos(-0.3, 0.3);
  std::uniform_real_distribution<double> eta(-1.2, 1.2), om(0.15, 1.42), scale(0.75, 1.35);
  std::uniform_int_distribution<int> quadrant(0, 3);
  for (int trial = 0; trial < 40; ++trial) {
    Superquadric sq;  // normalised units, as the fits see the cloud
    sq.a = Vec3d(size(g), size(g), size(g));
    sq.e1 = e(g);
    sq.e2 = e(g);
    sq.R = (Eigen::AngleAxisd(ang(g), Vec3d::UnitZ()) * Eigen::AngleAxisd(ang(g), Vec3d::UnitY()) *
            Eigen::AngleAxisd(ang(g), Vec3d::UnitX())).toRotationMatrix();
    sq.t = Vec3d(pos(g), pos(g), pos(g));
    for (int k = 0; k < 10; ++k) {
      // A point off the surface (inside or outside), away from the axes' planes where the
      // residual has kinks.
      const double w = om(g) + 1.5707963267948966 * quadrant(g);
      const Vec3d s = sq.surface_point(eta(g), w);
      const Vec3f p = (sq.t + scale(g) * (s - sq.t)).cast<float>();
      FitGradient J;
      const double r = internal::point_residual(sq, residual, size_exponent, p, &J);
      ASSERT_TRUE(std::isfinite(r));
      EXPECT_FLOAT_EQ(static_cast<float>(r),
                      static_cast<float>(internal::point_residual(sq, residual, size_exponent, p, nullptr)));
      for (int d = 0; d < 11; ++d) {
        const double h = 1e-3;
        const double fd = (internal::point_residual(moved(sq, d, h), residual, size_exponent, p, nullptr) -
                           internal::point_residual(moved(sq, d, -h), residual, size_exponent, p, nullptr)) /
                          (2.0 * h);
        EXPECT_NEAR(J[d], fd, 2e-2 * std::max(std::abs(fd), std::abs(J[d])) + 2e-3)
            << "residual " << static_cast<int>(residual) << " trial " << trial << " point " << k
            << " parameter " << d;
        ++checked;
      }
    }
  }
}

TEST(FitKernel, AlgebraicDerivativesMatchCentralDifferences) {
  int checked = 0;
  check_derivatives(Residual::algebraic, 0.0, checked);
  EXPECT_EQ(checked, 40 * 10 * 11);
}

TEST(FitKernel, RadialDerivativesMatchCentralDifferences) {
  int checked = 0;
  check_derivatives(Residual::radial, 0.0, checked);
  EXPECT_EQ(checked, 40 * 10 * 11);
}

TEST(FitKernel, SizedRadialDerivativesMatchCentralDifferences) {
  int checked = 0;
  check_derivatives(Residual::sized_radial, 1.0, checked);
  check_derivatives(Residual::sized_radial, 0.5, checked);
  EXPECT_EQ(checked, 2 * 40 * 10 * 11);
}

TEST(FitKernel, SizedRadialIsTheRadialDistanceTimesTheSizeFactor) {
  Superquadric sq;
  sq.a = Vec3d(0.4, 0.5, 0.8);
  sq.e1 = 0.6;
  sq.e2 = 0.9;
  sq.t = Vec3d(0.1, -0.2, 0.05);
  const Vec3f p(0.5f, 0.3f, -0.4f);
  const double radial = internal::point_residual(sq, Residual::radial, 0.0, p, nullptr);
  EXPECT_NEAR(radial, sq.radial_distance(p.cast<double>()), 1e-5);
  const double sized = internal::point_residual(sq, Residual::sized_radial, 1.5, p, nullptr);
  EXPECT_NEAR(sized / radial, std::pow((0.4 + 0.5 + 0.8) / 3.0, 1.5), 1e-5);
}

// The hull's residuals with free space in front: a solid in front of the surface the
// camera saw costs, one behind it does not, and the gradient is the cost's (central
// differences), so LM is pushed away from the camera.
TEST(FitKernel, FreeSpaceInFrontCostsASolidNearerThanTheSurfaceSeen) {
  // The visible half of a sphere (radius 0.1, centre 1 m away), a point every 2 mm.
  Superquadric truth;
  truth.a = Vec3d(0.1, 0.1, 0.1);
  truth.t = Vec3d(0.0, 0.0, 1.0);
  std::vector<float> x, y, z;
  for (int i = -50; i <= 50; ++i)
    for (int j = -50; j <= 50; ++j) {
      const double px = 0.002 * i, py = 0.002 * j, r2 = px * px + py * py;
      if (r2 >= 0.0098) continue;
      x.push_back(static_cast<float>(px));
      y.push_back(static_cast<float>(py));
      z.push_back(static_cast<float>(1.0 - std::sqrt(0.01 - r2)));
    }
  auto field = std::make_unique<SilhouetteField>();
  ASSERT_TRUE(field->build(x.data(), y.data(), z.data(), x.size(), Vec3d::Zero(), 1.0, {}, true));
  const double margin = 0.005;
  auto cost = [&](const Superquadric& sq, double m, FitGradient* g) {
    return internal::silhouette_cost(sq, *field, Vec3d::Zero(), 1.0, 1.0, m, g);
  };
  Superquadric small = truth;  // inside the silhouette everywhere
  small.a *= 0.8;
  EXPECT_EQ(cost(small, -1.0, nullptr), 0.0);
  EXPECT_EQ(cost(small, margin, nullptr), 0.0);  // behind the surface seen
  Superquadric nearer = small;
  nearer.t.z() -= 0.05;  // 3 cm in front of the surface at its centre
  EXPECT_EQ(cost(nearer, -1.0, nullptr), 0.0);  // the hull alone cannot see it
  FitGradient g;
  const double c = cost(nearer, margin, &g);
  EXPECT_GT(c, 0.0);
  EXPECT_LT(g[10], 0.0);  // moving the solid away from the camera (t_z up) lowers the cost
  for (int d = 0; d < 11; ++d) {
    const double h = 1e-5;
    const double fd = (cost(moved(nearer, d, h), margin, nullptr) - cost(moved(nearer, d, -h), margin, nullptr)) / (2 * h);
    EXPECT_NEAR(g[d], fd, 1e-3 * std::max(1.0, std::abs(fd))) << "parameter " << d;
  }
}

}  // namespace
}  // namespace sqpose
