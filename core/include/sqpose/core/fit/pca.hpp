// SPDX-License-Identifier: BSD-3-Clause
// Principal component analysis of a cloud: centroid, covariance eigen-decomposition and
// the extent along each principal axis: the superquadric fits' initial guess (Duncan et
// al., ICRA 2013, sec. III-A; Solina & Bajcsy 1990). Fixed-size Eigen, no allocation.
#pragma once

#include <span>

#include "sqpose/core/status.hpp"
#include "sqpose/core/types.hpp"

namespace sqpose {

struct Pca {
  Vec3d centroid = Vec3d::Zero();
  /// Columns: unit principal axes, ordered by decreasing variance, right-handed.
  Mat3d axes = Mat3d::Identity();
  Vec3d variances = Vec3d::Zero();   ///< eigenvalues of the covariance, decreasing
  Vec3d min_proj = Vec3d::Zero();    ///< min of (p - centroid) . axis_k over the points
  Vec3d max_proj = Vec3d::Zero();    ///< max of the same
  std::size_t points = 0;            ///< points used (finite ones)
  Vec3d extent() const { return max_proj - min_proj; }
};

/// PCA of three coordinate arrays of equal length (all finite).
/// \return Errc::too_few_points for fewer than 3 points, Errc::degenerate when all
/// points coincide or lie on a line (the two smaller variances vanish relative to the
/// largest), Errc::numerical_failure if the eigen-solver fails. Allocation: none.
Result<Pca> compute_pca(std::span<const float> x, std::span<const float> y, std::span<const float> z);

}  // namespace sqpose
