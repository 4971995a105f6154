// SPDX-License-Identifier: BSD-3-Clause
// PCA: two passes (mean, then centred covariance) for numerical robustness.
#include "sqpose/core/fit/pca.hpp"

#include <Eigen/Eigenvalues>
#include <cmath>
#include <limits>

namespace sqpose {

Result<Pca> compute_pca(std::span<const float> x, std::span<const float> y, std::span<const float> z) {
  SQPOSE_ASSERT(x.size() == y.size() && x.size() == z.size());
  const std::size_t n = x.size();
  if (n < 3) return unexpected(Errc::too_few_points, "PCA needs at least 3 points");
  Pca pca;
  pca.points = n;
  Vec3d sum = Vec3d::Zero();
  for (std::size_t i = 0; i < n; ++i) sum += Vec3d(x[i], y[i], z[i]);
  pca.centroid = sum / static_cast<double>(n);
  Mat3d cov = Mat3d::Zero();
  for (std::size_t i = 0; i < n; ++i) {
    const Vec3d d = Vec3d(x[i], y[i], z[i]) - pca.centroid;
    cov.noalias() += d * d.transpose();
  }
  cov /= static_cast<double>(n);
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

  pca.min_proj = Vec3d::Constant(std::numeric_limits<double>::infinity());
  pca.max_proj = -pca.min_proj;
  for (std::size_t i = 0; i < n; ++i) {
    const Vec3d pr = pca.axes.transpose() * (Vec3d(x[i], y[i], z[i]) - pca.centroid);
    pca.min_proj = pca.min_proj.cwiseMin(pr);
    pca.max_proj = pca.max_proj.cwiseMax(pr);
  }
  return pca;
}

}  // namespace sqpose
