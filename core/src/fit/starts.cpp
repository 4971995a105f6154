// SPDX-License-Identifier: BSD-3-Clause
// The starts (starts.hpp).
#include "starts.hpp"

#include <algorithm>
#include <cmath>

#include "sqpose/core/math/order_statistics.hpp"

namespace sqpose::fit {
namespace {

/// The q and 1 - q quantiles of the points (x, y, z)[0, n) along the PCA axes (k = 0..2)
/// and the world axes (k = 3..5), from an even subsample of at most kQuantileSamples.
void robust_extents(FitWorkspace& ws, const float* x, const float* y, const float* z, std::size_t n,
                    const Pca& pca, double q, Vec3d& pca_lo, Vec3d& pca_hi, Vec3d& box_lo, Vec3d& box_hi) {
  const std::size_t m = std::min(n, capacity::kQuantileSamples);
  const Eigen::Matrix3f At = pca.axes.transpose().cast<float>();
  const Vec3f c = pca.centroid.cast<float>();
  for (std::size_t j = 0; j < m; ++j) {
    const std::size_t i = j * n / m;
    const Vec3f p(x[i], y[i], z[i]);
    const Vec3f pr = At * (p - c);
    for (int k = 0; k < 3; ++k) {
      ws.quantile_sample[k][j] = pr[k];
      ws.quantile_sample[3 + k][j] = p[k];
    }
  }
  const std::size_t lo_i = static_cast<std::size_t>(q * static_cast<double>(m - 1));
  for (int k = 0; k < 6; ++k) {
    float lo, hi;
    tail_order_statistics(ws.quantile_sample[k], m, lo_i, lo, hi);
    if (k < 3) {
      pca_lo[k] = lo;
      pca_hi[k] = hi;
    } else {
      box_lo[k - 3] = lo;
      box_hi[k - 3] = hi;
    }
  }
}

/// MultiscaleOptions::density_filter on the start's sample p[0, n): keeps, in place and
/// in order, the points whose `leaf` voxel and its 26 neighbours hold at least `ratio`
/// times the median of that count over the sample. Returns how many it kept (all when the
/// grid does not fit its capacity at this leaf).
std::size_t keep_dense(FitWorkspace& ws, const CoordinateArrays& p, std::size_t n, const StartFilter& f) {
  VoxelGrid& g = ws.density_grid();  // the scales build it again
  if (!g.build({p.x, n}, {p.y, n}, {p.z, n}, f.leaf, f.origin, &f.box).ok()) return n;
  g.neighbourhood_counts({ws.density, g.size()});
  float* counts = ws.sample_counts();
  for (std::size_t i = 0; i < n; ++i) {
    const std::size_t v = g.find(Vec3f(p.x[i], p.y[i], p.z[i]));  // always found: the grid holds them
    counts[i] = v < g.size() ? static_cast<float>(ws.density[v]) : 0.0f;
  }
  float* copy = ws.sample_counts_copy();
  std::copy(counts, counts + n, copy);
  std::nth_element(copy, copy + n / 2, copy + n);
  const double threshold = f.ratio * copy[n / 2];
  std::size_t kept = 0;
  for (std::size_t i = 0; i < n; ++i) {
    if (!(counts[i] >= threshold)) continue;
    p.x[kept] = p.x[i];
    p.y[kept] = p.y[i];
    p.z[kept] = p.z[i];
    ++kept;
  }
  return kept;
}

}  // namespace

Status validate(const FitBounds& b) {
  if (!(b.e_min > 0.0) || !(b.e_max >= b.e_min) || !(b.size_min_fraction > 0.0) ||
      !(b.size_margin_fraction >= 0.0))
    return Status(Errc::invalid_argument, "invalid fit bounds");
  return {};
}

Result<Start> make_starts(FitWorkspace& ws, const FitBounds& b, const StartFilter* filter) {
  // PCA of an even subsample of at most kPcaSamples points (the start's sample): a start
  // needs the axes, not every point's vote.
  const PointArrays<capacity::kMaxCloudPoints>& cloud = ws.cloud;
  std::size_t m = std::min(cloud.n, capacity::kPcaSamples);
  const float *px = cloud.x, *py = cloud.y, *pz = cloud.z;
  const CoordinateArrays sample = ws.start_sample();
  if (m < cloud.n || filter != nullptr) {
    for (std::size_t j = 0; j < m; ++j) {
      const std::size_t i = j * cloud.n / m;
      sample.x[j] = cloud.x[i];
      sample.y[j] = cloud.y[i];
      sample.z[j] = cloud.z[i];
    }
    px = sample.x;
    py = sample.y;
    pz = sample.z;
  }
  Start s;
  if (filter != nullptr) {
    const std::size_t kept = keep_dense(ws, sample, m, *filter);
    s.set_aside = m - kept;
    m = kept;
  }
  auto pca_r = compute_pca({px, m}, {py, m}, {pz, m});
  if (!pca_r) return unexpected(pca_r.error());
  s.pca = *pca_r;
  Vec3d pca_lo, pca_hi, lo, hi;
  // The extents from the whole cloud, or from the filtered sample.
  const bool sampled = filter != nullptr;
  robust_extents(ws, sampled ? px : cloud.x, sampled ? py : cloud.y, sampled ? pz : cloud.z, sampled ? m : cloud.n,
                 s.pca, std::clamp(b.extent_quantile, 0.0, 0.49), pca_lo, pca_hi, lo, hi);
  Vec3d ext = pca_hi - pca_lo;
  if (!(ext.maxCoeff() > 0.0)) ext = s.pca.extent();  // fewer distinct points than quantiles
  s.max_extent = ext.maxCoeff();
  const double a_min = std::max(b.size_min_fraction * ext.maxCoeff(), 1e-6);
  const double margin = b.size_margin_fraction * ext.maxCoeff();
  const double diag = (hi - lo).norm();

  // Ellipsoid starts at the centroid with half the extent along each axis. The three
  // starts put principal axis 0, 1, 2 on the superquadric's z (cyclic, so right-handed).
  // Each start bounds its semi-axes by the cloud's extent along the principal axis it
  // starts on, plus a margin (Duncan et al.: bbox + 1.5 cm): unbounded, a single-view fit
  // grows into the hidden side.
  for (int k = 0; k < 3; ++k) {
    const int ix = (k + 1) % 3, iy = (k + 2) % 3, iz = k;
    Vector& lower = s.lower[k];
    Vector& upper = s.upper[k];
    lower.segment<3>(kA).setConstant(a_min);
    upper.segment<3>(kA) = Vec3d(ext[ix], ext[iy], ext[iz]).array() + margin;
    lower[kE1] = lower[kE2] = b.e_min;
    upper[kE1] = upper[kE2] = b.e_max;
    lower.segment<3>(kRot).setConstant(-kInf);
    upper.segment<3>(kRot).setConstant(kInf);
    lower.segment<3>(kT) = lo.array() - b.translation_margin * diag;
    upper.segment<3>(kT) = hi.array() + b.translation_margin * diag;

    Superquadric sq;
    sq.R.col(0) = s.pca.axes.col(ix);
    sq.R.col(1) = s.pca.axes.col(iy);
    sq.R.col(2) = s.pca.axes.col(iz);
    sq.a = Vec3d(0.5 * ext[ix], 0.5 * ext[iy], 0.5 * ext[iz]);
    sq.e1 = sq.e2 = std::clamp(1.0, b.e_min, b.e_max);
    sq.t = s.pca.centroid + s.pca.axes * (0.5 * (pca_lo + pca_hi));
    s.starts[k] = pack(sq).cwiseMax(lower).cwiseMin(upper);
  }
  return s;
}

}  // namespace sqpose::fit
