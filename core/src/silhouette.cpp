// SPDX-License-Identifier: BSD-3-Clause
// The silhouette distance field: see the header.
#include "sqpose/core/fit/silhouette.hpp"

#include <algorithm>
#include <cmath>

#include "silhouette_internal.hpp"
#include "sqpose/core/detail/kernel_clones.hpp"
#include "sqpose/core/math/even_subsample.hpp"

namespace sqpose {

void SilhouetteField::box_threshold(int r, int at_least) {
  // Separable window sums: along each row from its prefix sums (into dist_), then a
  // sliding window down the columns, a whole row at a time (vectorises): mask_ = (sum over
  // the (2r+1)^2 window >= at_least). Float is exact for these counts.
  // A row's window sum at u is S[min(u + r + 1, kSide)] - S[max(u - r, 0)] (S: the prefix
  // sums, S[0] = 0); on the prefix padded with r zeros in front and its total behind,
  // t[j] = S[clamp(j - r, 0, kSide)], it is t[u + 2r + 1] - t[u]: no bounds in the loop.
  r = std::clamp(r, 0, kSide);
  // Only rows [first, last] of the mask hold cells (the object's box with its margin is
  // about two thirds of the grid): the other rows' sums are zero, and no output row
  // farther than r from them can reach at_least >= 1. The sums are exact small integers,
  // so skipping the zeros changes no bit.
  int first = kSide, last = -1;
  for (int v = 0; v < kSide; ++v) {
    const std::uint8_t* m = mask_ + v * kSide;
    std::uint32_t any = 0;
    for (int u = 0; u < kSide; ++u) any |= m[u];
    if (any != 0) {
      first = std::min(first, v);
      last = v;
    }
  }
  if (last < 0 || at_least < 1) {
    // An empty mask stays empty for at_least >= 1 (and every cell passes a threshold of 0).
    std::fill(mask_, mask_ + kSide * kSide, static_cast<std::uint8_t>(at_least < 1 ? 1 : 0));
    return;
  }
  int t[kSide + 2 * kSide + 1];
  for (int v = first; v <= last; ++v) {
    const std::uint8_t* m = mask_ + v * kSide;
    float* out = dist_ + v * kSide;
    for (int j = 0; j <= r; ++j) t[j] = 0;
    for (int k = 0; k < kSide; ++k) t[r + 1 + k] = t[r + k] + m[k];
    for (int j = r + kSide + 1; j <= kSide + 2 * r; ++j) t[j] = t[r + kSide];
    const int* hi = t + 2 * r + 1;
    for (int u = 0; u < kSide; ++u) out[u] = static_cast<float>(hi[u] - t[u]);
  }
  // Output rows [lo, hi] are those within r of a row that holds cells; the window of row
  // v spans rows v - r .. v + r, of which only those in [first, last] add anything.
  const int lo = std::max(0, first - r), hi = std::min(kSide - 1, last + r);
  std::fill(mask_, mask_ + lo * kSide, std::uint8_t{0});
  std::fill(mask_ + (hi + 1) * kSide, mask_ + kSide * kSide, std::uint8_t{0});
  float acc[kSide] = {};
  for (int k = std::max(first, lo - r); k < lo + r && k <= last; ++k)
    for (int u = 0; u < kSide; ++u) acc[u] += dist_[k * kSide + u];
  const float limit = static_cast<float>(at_least);
  for (int v = lo; v <= hi; ++v) {
    if (v + r >= first && v + r <= last)
      for (int u = 0; u < kSide; ++u) acc[u] += dist_[(v + r) * kSide + u];
    if (v - r - 1 >= first && v - r - 1 <= last)
      for (int u = 0; u < kSide; ++u) acc[u] -= dist_[(v - r - 1) * kSide + u];
    std::uint8_t* m = mask_ + v * kSide;
    for (int u = 0; u < kSide; ++u) m[u] = static_cast<std::uint8_t>(acc[u] >= limit);
  }
}

namespace {

constexpr int kRow = SilhouetteField::kSide;

// The in-row passes of the chamfer: d[u] = min over j >= 0 of d[u - j] + j (left to
// right; right to left: d[u + j] + j). As a scan (d[u] = min(d[u], d[u - 1] + 1), u
// rising) each element waits for the one before: a chain of 128 dependent adds and mins
// a row. By doubling instead (Hillis-Steele): after the pass with shift s every element
// holds the least of d[u - j] + j over j < 2s, so seven passes (between two scratch rows,
// the last one back into the row) cover it, each a loop without a carried dependence (it
// vectorises). The same minima, rounded once a pass instead of once a cell (d + 1 + 1
// against d + 2, where d holds sqrt(2) terms): within an ulp of the scan's (the test
// Silhouette.ChamferFieldMatchesTheSerialScan compares them: the same bits on its masks).
static_assert(kRow == 128, "spread: seven doubling passes cover 128 cells");
// One pass: to[u] = min(from[u], from[u - s] + s) (right; left: from[u + s] + s).
template <bool kRight>
[[gnu::always_inline]] inline void spread_step(const float* __restrict from, float* __restrict to, int s) {
  const float fs = static_cast<float>(s);
  if constexpr (kRight) {
    for (int u = 0; u < s; ++u) to[u] = from[u];
    for (int u = s; u < kRow; ++u) to[u] = std::min(from[u], from[u - s] + fs);
  } else {
    for (int u = 0; u + s < kRow; ++u) to[u] = std::min(from[u], from[u + s] + fs);
    for (int u = kRow - s; u < kRow; ++u) to[u] = from[u];
  }
}
template <bool kRight>
[[gnu::always_inline]] inline void spread(const float* src, float* dst) {
  float a[kRow], b[kRow];
  spread_step<kRight>(src, a, 1);
  spread_step<kRight>(a, b, 2);
  spread_step<kRight>(b, a, 4);
  spread_step<kRight>(a, b, 8);
  spread_step<kRight>(b, a, 16);
  spread_step<kRight>(a, b, 32);
  spread_step<kRight>(b, dst, 64);
}

// The terms from the neighbouring row p (the one before in the forward pass, after in the
// backward one): out[u] = min(d[u], p[u] + 1, min(p[u - 1], p[u + 1]) + sqrt 2), into a
// separate row (updated in place, g++ 12 kept the backward pass's loop scalar).
[[gnu::always_inline]] inline void from_row(const float* __restrict d, const float* __restrict p,
                                            float* __restrict out) {
  constexpr float kDiag = 1.41421356f;
  out[0] = std::min(d[0], std::min(p[0] + 1.0f, p[1] + kDiag));
  for (int u = 1; u + 1 < kRow; ++u) out[u] = std::min(d[u], std::min(p[u] + 1.0f, std::min(p[u - 1], p[u + 1]) + kDiag));
  out[kRow - 1] = std::min(d[kRow - 1], std::min(p[kRow - 1] + 1.0f, p[kRow - 2] + kDiag));
}

}  // namespace

namespace internal {

SQPOSE_KERNEL_CLONES
void chamfer_field(const std::uint8_t* mask, float* dist) {
  // Chamfer distance (1, sqrt 2) to the mask, two passes; in each row the terms from the
  // row before are taken a whole row at a time (from_row), then the ones along the row
  // (spread).
  constexpr int kSide = SilhouetteField::kSide;
  constexpr float kFar = 1e6f;
  for (int i = 0; i < kSide * kSide; ++i) dist[i] = mask[i] ? 0.0f : kFar;
  float r[kSide];
  spread<true>(dist, dist);  // row 0
  for (int v = 1; v < kSide; ++v) {
    float* d = dist + v * kSide;
    from_row(d, d - kSide, r);
    spread<true>(r, d);
  }
  spread<false>(dist + (kSide - 1) * kSide, dist + (kSide - 1) * kSide);  // the last row, right to left
  for (int v = kSide - 2; v >= 0; --v) {
    float* d = dist + v * kSide;
    from_row(d, d + kSide, r);
    spread<false>(r, d);
  }
}

}  // namespace internal

void SilhouetteField::chamfer() { internal::chamfer_field(mask_, dist_); }

namespace internal {

SQPOSE_KERNEL_CLONES
void window_min_field(float* field, float* scratch, int r) {
  // Separable: along the rows into `scratch`, then down the columns back into `field`.
  // Each pass takes the least of 2r + 1 shifted copies, a whole line at a time (loops
  // without a carried dependence: they vectorise); beyond the grid counts as +inf. A
  // minimum is exact in any order, so the result is that of the plain double loop.
  constexpr int kSide = SilhouetteField::kSide;
  r = std::clamp(r, 0, kSide);
  float pad[3 * kSide];
  std::fill(pad, pad + 3 * kSide, INFINITY);
  for (int v = 0; v < kSide; ++v) {
    const float* row = field + v * kSide;
    float* out = scratch + v * kSide;
    std::copy(row, row + kSide, pad + r);  // pad[r + u] = row[u]
    std::copy(pad, pad + kSide, out);      // shift 0: u - r
    for (int s = 1; s <= 2 * r; ++s) {
      const float* shifted = pad + s;
      for (int u = 0; u < kSide; ++u) out[u] = std::min(out[u], shifted[u]);
    }
  }
  for (int v = 0; v < kSide; ++v) {
    float* out = field + v * kSide;
    const int k0 = std::max(0, v - r), k1 = std::min(kSide - 1, v + r);
    std::copy(scratch + k0 * kSide, scratch + (k0 + 1) * kSide, out);
    for (int k = k0 + 1; k <= k1; ++k) {
      const float* row = scratch + k * kSide;
      for (int u = 0; u < kSide; ++u) out[u] = std::min(out[u], row[u]);
    }
  }
}

}  // namespace internal

void SilhouetteField::window_min(int r) { internal::window_min_field(near_, dist_, r); }

namespace {

/// The box of the points' directions (u, v) = (x/z, y/z) in the cloud frame and their
/// least depth (float: a cell is far coarser than its rounding).
struct DirectionBox {
  float ulo, uhi, vlo, vhi, zmin;
};

/// DirectionBox of an even subsample of m of the n points (cloud frame: o + sc * p): on
/// the whole cloud in 8 independent lanes (vectorises), then across them.
DirectionBox direction_box(const float* x, const float* y, const float* z, std::size_t n, std::size_t m, float ox,
                           float oy, float oz, float sc) {
  constexpr int L = 8;
  float lulo[L], luhi[L], lvlo[L], lvhi[L], lzmin[L];
  for (int l = 0; l < L; ++l) {
    lulo[l] = lvlo[l] = lzmin[l] = INFINITY;
    luhi[l] = lvhi[l] = -INFINITY;
  }
  auto visit = [&](std::size_t i, int l) {
    const float zc = oz + sc * z[i];
    const float iz = 1.0f / zc;
    const float u = (ox + sc * x[i]) * iz, v = (oy + sc * y[i]) * iz;
    lzmin[l] = std::min(lzmin[l], zc);
    lulo[l] = std::min(lulo[l], u);
    luhi[l] = std::max(luhi[l], u);
    lvlo[l] = std::min(lvlo[l], v);
    lvhi[l] = std::max(lvhi[l], v);
  };
  std::size_t first = 0;  // lanes of L points while the sample is the whole cloud
  if (m == n)
    for (; first + L <= m; first += L)
      for (int l = 0; l < L; ++l) visit(first + l, l);
  EvenSubsample rest(n, m, first);
  for (std::size_t j = first; j < m; ++j, rest.next()) visit(rest.index(), 0);
  DirectionBox b{lulo[0], luhi[0], lvlo[0], lvhi[0], lzmin[0]};
  for (int l = 1; l < L; ++l) {
    b.ulo = std::min(b.ulo, lulo[l]);
    b.uhi = std::max(b.uhi, luhi[l]);
    b.vlo = std::min(b.vlo, lvlo[l]);
    b.vhi = std::max(b.vhi, lvhi[l]);
    b.zmin = std::min(b.zmin, lzmin[l]);
  }
  return b;
}

/// The median depth (cloud units) of an even subsample of the n points.
double median_depth(const float* z, std::size_t n, const Vec3d& offset, double scale) {
  constexpr std::size_t kSamples = 255;
  float zs[kSamples];
  const std::size_t k = std::min(n, kSamples);
  for (std::size_t j = 0; j < k; ++j) zs[j] = static_cast<float>(offset.z() + scale * z[j * n / k]);
  std::nth_element(zs, zs + k / 2, zs + k);
  return zs[k / 2];
}

}  // namespace

void SilhouetteField::join_occluded(const OccludedDirections& occluded, float cu0, float cv0, float inv_h) {
  // The cells are marked on a grid with a one-cell border, then dilated into the mask row
  // by row (a loop that vectorises, not 9 writes a direction).
  constexpr int kB = kSide + 2;
  std::fill(hit_, hit_ + kB * kB, std::uint8_t{0});
  for (std::size_t j = 0; j < occluded.n; ++j) {
    const float fu = (occluded.u[j] - cu0) * inv_h, fv = (occluded.v[j] - cv0) * inv_h;
    if (!(fu >= -1.0f && fu < kSide + 1.0f && fv >= -1.0f && fv < kSide + 1.0f)) continue;  // NaN too
    const int cu = static_cast<int>(std::floor(fu)), cv = static_cast<int>(std::floor(fv));  // -1 .. kSide
    hit_[(cv + 1) * kB + (cu + 1)] = 1;
  }
  for (int v = 0; v < kSide; ++v) {
    // Mask cell (u, v) is hit cell (u + 1, v + 1); its 3 x 3 window: rows v .. v + 2,
    // columns u .. u + 2 of the bordered grid.
    const std::uint8_t* r0 = hit_ + v * kB;
    const std::uint8_t* r1 = r0 + kB;
    const std::uint8_t* r2 = r1 + kB;
    std::uint8_t* row = mask_ + v * kSide;
    for (int u = 0; u < kSide; ++u) {
      const std::uint8_t any = static_cast<std::uint8_t>((r0[u] | r0[u + 1] | r0[u + 2]) | (r1[u] | r1[u + 1] | r1[u + 2]) |
                                                         (r2[u] | r2[u + 1] | r2[u + 2]));
      row[u] = static_cast<std::uint8_t>(row[u] | any);
    }
  }
}

bool SilhouetteField::build(const float* x, const float* y, const float* z, std::size_t n, const Vec3d& offset,
                            double scale, const OccludedDirections& occluded, bool front_depths) {
  valid_ = near_valid_ = false;
  if (n < 32 || !(scale > 0.0)) return false;
  // An even subsample of at most kSilhouettePoints points draws it: the window below
  // adapts to their spacing.
  const std::size_t m = std::min(n, capacity::kSilhouettePoints);
  const float ox = static_cast<float>(offset.x()), oy = static_cast<float>(offset.y()),
              oz = static_cast<float>(offset.z()), sc = static_cast<float>(scale);
  const DirectionBox box = direction_box(x, y, z, n, m, ox, oy, oz, sc);
  const float ulo = box.ulo, uhi = box.uhi, vlo = box.vlo, vhi = box.vhi;
  if (!(box.zmin > 1e-6f * std::abs(oz) && box.zmin > 0.0f)) return false;
  const double span = std::max(uhi - ulo, vhi - vlo);
  if (!(span > 0.0) || span > 2.0) return false;
  // The grid: the box and a quarter of its span around it, square cells.
  h_ = 1.5 * span / kSide;
  u0_ = 0.5 * (ulo + uhi) - (0.5 * kSide - 0.5) * h_;
  v0_ = 0.5 * (vlo + vhi) - (0.5 * kSide - 0.5) * h_;
  // Points per cell (saturating), and the nearest depth of each cell's points.
  std::fill(mask_, mask_ + kSide * kSide, std::uint8_t{0});
  if (front_depths) std::fill(near_, near_ + kSide * kSide, INFINITY);
  const float inv_h = static_cast<float>(1.0 / h_);
  const float cu0 = static_cast<float>(u0_) - 0.5f * static_cast<float>(h_),
              cv0 = static_cast<float>(v0_) - 0.5f * static_cast<float>(h_);
  EvenSubsample each(n, m);
  for (std::size_t j = 0; j < m; ++j, each.next()) {
    const std::size_t i = each.index();
    const float zc = oz + sc * z[i];
    const float iz = 1.0f / zc;
    const int cu = std::clamp(static_cast<int>(((ox + sc * x[i]) * iz - cu0) * inv_h), 0, kSide - 1);
    const int cv = std::clamp(static_cast<int>(((oy + sc * y[i]) * iz - cv0) * inv_h), 0, kSide - 1);
    std::uint8_t& c = mask_[cv * kSide + cu];
    c = static_cast<std::uint8_t>(c + (c < 255));
    if (front_depths) {
      float& near = near_[cv * kSide + cu];
      near = std::min(near, zc);
    }
  }
  // The window of a cell: about one point spacing around it (the spacing estimated from
  // the box's area). A cell is in the silhouette when its window holds at least
  // kMinPoints points: the object's surface fills its windows, isolated outliers and
  // flying pixels do not. Then a dilation by the window closes the gaps between points
  // (missing pixels, sparse far objects) and restores the edges the threshold ate.
  constexpr int kMinPoints = 3;
  const double spacing = std::sqrt(0.6 * std::max<double>(uhi - ulo, 1e-12) * std::max<double>(vhi - vlo, 1e-12) / m);
  const int r = std::clamp(static_cast<int>(std::lround(spacing / h_)), 1, 8);
  box_threshold(r, kMinPoints);  // cells whose window holds kMinPoints points
  box_threshold(r, 1);           // the dilation: cells whose window holds one of them
  if (front_depths) window_min(r);  // the nearest depth over the same window
  // Where something stood in front, the camera could not see whether the object is there:
  // the cells of those directions (one cell beyond the grid too) and their 8 neighbours
  // join the silhouette.
  if (occluded.n > 0) join_occluded(occluded, cu0, cv0, inv_h);
  chamfer();
  depth_ = median_depth(z, n, offset, scale);
  valid_ = true;
  near_valid_ = front_depths;
  return true;
}

namespace {

/// SilhouetteField::distance, branch-free so that a loop over directions vectorises (the
/// gathers of the four cells aside); the values are those of the plain formula.
[[gnu::always_inline]] inline double field_distance(const float* dist, double u0, double v0, double h, double depth,
                                                    double u, double v, double& d_du, double& d_dv) {
  constexpr int kSide = SilhouetteField::kSide;
  const double fu = (u - u0) / h, fv = (v - v0) / h;
  const double cu = std::clamp(fu, 0.0, kSide - 1.0), cv = std::clamp(fv, 0.0, kSide - 1.0);
  const int iu = std::min(static_cast<int>(cu), kSide - 2), iv = std::min(static_cast<int>(cv), kSide - 2);
  const double tu = cu - iu, tv = cv - iv;
  // Four float loads at an int offset, then widened: g++ 12 vectorises the loop (AVX2
  // gathers) in this form; the same loads widened straight into double (through a pointer
  // or at a 64-bit offset) left it scalar ("no vectype for stmt" from -fopt-info-vec-missed).
  const int o = iv * kSide + iu;
  const float f00 = dist[o], f10 = dist[o + 1], f01 = dist[o + kSide], f11 = dist[o + kSide + 1];
  const double d00 = f00, d10 = f10, d01 = f01, d11 = f11;
  double d = (1 - tv) * ((1 - tu) * d00 + tu * d10) + tv * ((1 - tu) * d01 + tu * d11);
  double gu = (fu == cu) ? (1 - tv) * (d10 - d00) + tv * (d11 - d01) : 0.0;
  double gv = (fv == cv) ? (1 - tu) * (d01 - d00) + tu * (d11 - d10) : 0.0;
  // Beyond the grid: the straight-line distance to its edge on top (e = 0 inside it, where
  // adding 0 changes nothing: d, gu, gv are never -0 there).
  const double eu = fu - cu, ev = fv - cv;
  const double e2 = eu * eu + ev * ev;
  const bool beyond = e2 > 0.0;
  const double e = std::sqrt(e2), e_or_1 = beyond ? e : 1.0;
  d += e;
  gu += beyond ? eu / e_or_1 : 0.0;
  gv += beyond ? ev / e_or_1 : 0.0;
  // Cells -> direction units (h) -> cloud units at the typical depth.
  d_du = gu * depth;
  d_dv = gv * depth;
  return d * (h * depth);
}

}  // namespace

float SilhouetteField::nearest_depth(double u, double v) const noexcept {
  if (!near_valid_) return INFINITY;
  const double fu = (u - u0_) / h_ + 0.5, fv = (v - v0_) / h_ + 0.5;  // cell i spans [i, i + 1)
  if (!(fu >= 0.0 && fu < kSide && fv >= 0.0 && fv < kSide)) return INFINITY;  // NaN too
  return near_[static_cast<int>(fv) * kSide + static_cast<int>(fu)];
}

double SilhouetteField::distance(double u, double v, double& d_du, double& d_dv) const noexcept {
  d_du = d_dv = 0.0;
  if (!valid_) return 0.0;
  return field_distance(dist_, u0_, v0_, h_, depth_, u, v, d_du, d_dv);
}

SQPOSE_KERNEL_CLONES
void SilhouetteField::distances(const double* __restrict u, const double* __restrict v, std::size_t n,
                                double* __restrict d, double* __restrict d_du, double* __restrict d_dv) const noexcept {
  if (!valid_) {
    for (std::size_t i = 0; i < n; ++i) d[i] = d_du[i] = d_dv[i] = 0.0;
    return;
  }
  const float* dist = dist_;
  const double u0 = u0_, v0 = v0_, h = h_, depth = depth_;
  for (std::size_t i = 0; i < n; ++i) d[i] = field_distance(dist, u0, v0, h, depth, u[i], v[i], d_du[i], d_dv[i]);
}

}  // namespace sqpose
