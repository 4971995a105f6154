// SPDX-License-Identifier: BSD-3-Clause
// PCA: two passes (mean, then centred covariance) for numerical robustness, then the
// extent along the axes.
#include "sqpose/core/fit/pca.hpp"

#include "kernel_clones.hpp"

#include <Eigen/Eigenvalues>
#include <algorithm>
#include <cmath>
#include <limits>

namespace sqpose {

SQPOSE_KERNEL_CLONES
Result<Pca> compute_pca(std::span<const float> x, std::span<const float> y, std::span<const float> z) {
  SQPOSE_ASSERT(x.size() == y.size() && x.size() == z.size());
  const std::size_t n = x.size();
  if (n < 3) return unexpected(Errc::too_few_points, "PCA needs at least 3 points");
  Pca pca;
  pca.points = n;
  // Sums over 4 independent lanes per quantity: the loops vectorise without
  // reassociating anything, so results are the same on every target.
  constexpr int L = 4;
  double sx[L] = {}, sy[L] = {}, sz[L] = {};
  std::size_t i = 0;
  for (; i + L <= n; i += L)
    for (int l = 0; l < L; ++l) {
      sx[l] += x[i + l];
      sy[l] += y[i + l];
      sz[l] += z[i + l];
    }
  for (; i < n; ++i) {
    sx[0] += x[i];
    sy[0] += y[i];
    sz[0] += z[i];
  }
  const double inv_n = 1.0 / static_cast<double>(n);
  pca.centroid = Vec3d((sx[0] + sx[1]) + (sx[2] + sx[3]), (sy[0] + sy[1]) + (sy[2] + sy[3]),
                       (sz[0] + sz[1]) + (sz[2] + sz[3])) * inv_n;
  const double mx = pca.centroid.x(), my = pca.centroid.y(), mz = pca.centroid.z();
  double cxx[L] = {}, cxy[L] = {}, cxz[L] = {}, cyy[L] = {}, cyz[L] = {}, czz[L] = {};
  auto moments = [&](std::size_t j, int l) {
    const double dx = x[j] - mx, dy = y[j] - my, dz = z[j] - mz;
    cxx[l] += dx * dx;
    cxy[l] += dx * dy;
    cxz[l] += dx * dz;
    cyy[l] += dy * dy;
    cyz[l] += dy * dz;
    czz[l] += dz * dz;
  };
  for (i = 0; i + L <= n; i += L)
    for (int l = 0; l < L; ++l) moments(i + l, l);
  for (; i < n; ++i) moments(i, 0);
  auto total = [](const double* v) { return (v[0] + v[1]) + (v[2] + v[3]); };
  Mat3d cov;
  cov << total(cxx), total(cxy), total(cxz), total(cxy), total(cyy), total(cyz), total(cxz),
      total(cyz), total(czz);
  cov *= inv_n;
  if (!cov.allFinite()) return unexpected(Errc::numerical_failure, "covariance not finite");

  Eigen::SelfAdjointEigenSolver<Mat3d> solver(cov);
  if (solver.info() != Eigen::Success) return unexpected(Errc::numerical_failure, "eigen-decomposition failed");
  // Eigen orders eigenvalues increasing; we want decreasing.
  const Vec3d ev = solver.eigenvalues();
  const Mat3d V = solver.eigenvectors();
  pca.variances = Vec3d(ev[2], ev[1], ev[0]).cwiseMax(0.0);
  pca.axes.col(0) = V.col(2);
  pca.axes.col(1) = V.col(1);
  pca.axes.col(2) = pca.axes.col(0).cross(pca.axes.col(1));  // right-handed
  if (!(pca.variances[0] > 0.0)) return unexpected(Errc::degenerate, "all points coincide");
  // Collinear: the second spread is below 1e-6 of the first (in standard deviations:
  // 1e-3). A planar cloud is fine: the fit gets a thin solid.
  if (pca.variances[1] <= 1e-6 * pca.variances[0]) return unexpected(Errc::degenerate, "points are collinear");

  // Extent along each axis (float: this is an initial guess and a bound).
  const Eigen::Matrix3f At = pca.axes.transpose().cast<float>();
  const float fx = static_cast<float>(mx), fy = static_cast<float>(my), fz = static_cast<float>(mz);
  float lo[3][L], hi[3][L];
  for (int k = 0; k < 3; ++k)
    for (int l = 0; l < L; ++l) {
      lo[k][l] = std::numeric_limits<float>::infinity();
      hi[k][l] = -std::numeric_limits<float>::infinity();
    }
  auto extent = [&](std::size_t j, int l) {
    const float dx = x[j] - fx, dy = y[j] - fy, dz = z[j] - fz;
    for (int k = 0; k < 3; ++k) {
      const float p = At(k, 0) * dx + At(k, 1) * dy + At(k, 2) * dz;
      lo[k][l] = p < lo[k][l] ? p : lo[k][l];
      hi[k][l] = p > hi[k][l] ? p : hi[k][l];
    }
  };
  for (i = 0; i + L <= n; i += L)
    for (int l = 0; l < L; ++l) extent(i + l, l);
  for (; i < n; ++i) extent(i, 0);
  for (int k = 0; k < 3; ++k) {
    pca.min_proj[k] = std::min(std::min(lo[k][0], lo[k][1]), std::min(lo[k][2], lo[k][3]));
    pca.max_proj[k] = std::max(std::max(hi[k][0], hi[k][1]), std::max(hi[k][2], hi[k][3]));
  }
  return pca;
}

}  // namespace sqpose
