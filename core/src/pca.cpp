// SPDX-License-Identifier: BSD-3-Clause
// PCA: two passes (mean, then centred covariance) for numerical robustness, then the
// extent along the axes. Each pass runs over chunks of points in 8 float lanes per
// quantity (so g++ vectorises it without reassociating anything: the results are the
// same on every target) and adds each chunk's lanes into double. The mean is taken
// relative to the first point, so far-away clouds keep their precision.
#include "sqpose/core/fit/pca.hpp"

#include "sqpose/core/detail/kernel_clones.hpp"

#include <Eigen/Eigenvalues>
#include <algorithm>
#include <cmath>
#include <limits>

namespace sqpose {
namespace {

constexpr int L = 8;                 // float lanes per quantity
constexpr std::size_t kChunk = 256;  // points per chunk (32 per lane): float sums stay exact to ~1e-6

/// The fixed-order sum of one quantity's lanes.
inline double lane_total(const float* v) {
  return ((static_cast<double>(v[0]) + v[1]) + (static_cast<double>(v[2]) + v[3])) +
         ((static_cast<double>(v[4]) + v[5]) + (static_cast<double>(v[6]) + v[7]));
}

// The passes are always inlined: each runs in compute_pca's clone of its target.

/// Pass 1: the mean of p - p0, p0 the first point.
[[gnu::always_inline]] inline Vec3d mean_from_first(const float* __restrict x, const float* __restrict y,
                                                     const float* __restrict z, std::size_t n) {
  const float x0 = x[0], y0 = y[0], z0 = z[0];
  double sx = 0.0, sy = 0.0, sz = 0.0;
  std::size_t i = 0;
  for (; i + kChunk <= n; i += kChunk) {
    float lx[L] = {}, ly[L] = {}, lz[L] = {};
    for (std::size_t j = i; j < i + kChunk; j += L)
      for (int l = 0; l < L; ++l) {
        lx[l] += x[j + l] - x0;
        ly[l] += y[j + l] - y0;
        lz[l] += z[j + l] - z0;
      }
    sx += lane_total(lx);
    sy += lane_total(ly);
    sz += lane_total(lz);
  }
  for (; i < n; ++i) {
    sx += static_cast<double>(x[i] - x0);
    sy += static_cast<double>(y[i] - y0);
    sz += static_cast<double>(z[i] - z0);
  }
  const double inv_n = 1.0 / static_cast<double>(n);
  return Vec3d(sx * inv_n, sy * inv_n, sz * inv_n);
}

/// Pass 2: the covariance from the centred second moments, p - mean = (p - p0) - shift.
[[gnu::always_inline]] inline Mat3d covariance(const float* __restrict x, const float* __restrict y,
                                               const float* __restrict z, std::size_t n, const Vec3d& shift) {
  const float x0 = x[0], y0 = y[0], z0 = z[0];
  const float mx = static_cast<float>(shift.x()), my = static_cast<float>(shift.y()),
              mz = static_cast<float>(shift.z());
  double mom[6] = {};  // xx xy xz yy yz zz
  auto add_moments = [&](float dx, float dy, float dz, double* m) {
    m[0] += static_cast<double>(dx) * dx;
    m[1] += static_cast<double>(dx) * dy;
    m[2] += static_cast<double>(dx) * dz;
    m[3] += static_cast<double>(dy) * dy;
    m[4] += static_cast<double>(dy) * dz;
    m[5] += static_cast<double>(dz) * dz;
  };
  std::size_t i = 0;
  for (; i + kChunk <= n; i += kChunk) {
    float c[6][L] = {};
    for (std::size_t j = i; j < i + kChunk; j += L)
      for (int l = 0; l < L; ++l) {
        const float dx = (x[j + l] - x0) - mx, dy = (y[j + l] - y0) - my, dz = (z[j + l] - z0) - mz;
        c[0][l] += dx * dx;
        c[1][l] += dx * dy;
        c[2][l] += dx * dz;
        c[3][l] += dy * dy;
        c[4][l] += dy * dz;
        c[5][l] += dz * dz;
      }
    for (int k = 0; k < 6; ++k) mom[k] += lane_total(c[k]);
  }
  for (; i < n; ++i) add_moments((x[i] - x0) - mx, (y[i] - y0) - my, (z[i] - z0) - mz, mom);
  Mat3d cov;
  cov << mom[0], mom[1], mom[2], mom[1], mom[3], mom[4], mom[2], mom[4], mom[5];
  cov *= 1.0 / static_cast<double>(n);
  return cov;
}

/// Pass 3: the extent of p - mean along each of pca's axes (float: this is an initial
/// guess and a bound), into pca.min_proj and pca.max_proj.
[[gnu::always_inline]] inline void axis_extents(const float* __restrict x, const float* __restrict y,
                                                const float* __restrict z, std::size_t n, const Vec3d& shift,
                                                Pca& pca) {
  const float x0 = x[0], y0 = y[0], z0 = z[0];
  const float mx = static_cast<float>(shift.x()), my = static_cast<float>(shift.y()),
              mz = static_cast<float>(shift.z());
  float A[3][3];
  for (int r = 0; r < 3; ++r)
    for (int c = 0; c < 3; ++c) A[r][c] = static_cast<float>(pca.axes(c, r));  // rows: axes
  float lo[3][L], hi[3][L];
  for (int k = 0; k < 3; ++k)
    for (int l = 0; l < L; ++l) {
      lo[k][l] = std::numeric_limits<float>::infinity();
      hi[k][l] = -std::numeric_limits<float>::infinity();
    }
  auto extent = [&](std::size_t j, int l) {
    const float dx = (x[j] - x0) - mx, dy = (y[j] - y0) - my, dz = (z[j] - z0) - mz;
    const float p0 = A[0][0] * dx + A[0][1] * dy + A[0][2] * dz;
    const float p1 = A[1][0] * dx + A[1][1] * dy + A[1][2] * dz;
    const float p2 = A[2][0] * dx + A[2][1] * dy + A[2][2] * dz;
    lo[0][l] = std::min(lo[0][l], p0);
    lo[1][l] = std::min(lo[1][l], p1);
    lo[2][l] = std::min(lo[2][l], p2);
    hi[0][l] = std::max(hi[0][l], p0);
    hi[1][l] = std::max(hi[1][l], p1);
    hi[2][l] = std::max(hi[2][l], p2);
  };
  std::size_t i = 0;
  for (; i + L <= n; i += L)
    for (int l = 0; l < L; ++l) extent(i + l, l);
  for (; i < n; ++i) extent(i, 0);
  for (int k = 0; k < 3; ++k) {
    pca.min_proj[k] = *std::min_element(lo[k], lo[k] + L);
    pca.max_proj[k] = *std::max_element(hi[k], hi[k] + L);
  }
}

}  // namespace

SQPOSE_KERNEL_CLONES
Result<Pca> compute_pca(std::span<const float> xs, std::span<const float> ys, std::span<const float> zs) {
  SQPOSE_ASSERT(xs.size() == ys.size() && xs.size() == zs.size());
  const std::size_t n = xs.size();
  if (n < 3) return unexpected(Errc::too_few_points, "PCA needs at least 3 points");
  const float* __restrict x = xs.data();
  const float* __restrict y = ys.data();
  const float* __restrict z = zs.data();
  Pca pca;
  pca.points = n;
  const Vec3d shift = mean_from_first(x, y, z, n);  // mean - p0
  pca.centroid = Vec3d(x[0], y[0], z[0]) + shift;
  const Mat3d cov = covariance(x, y, z, n, shift);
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
  axis_extents(x, y, z, n, shift, pca);
  return pca;
}

}  // namespace sqpose
