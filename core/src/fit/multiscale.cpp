// SPDX-License-Identifier: BSD-3-Clause
// The superquadric fits: the per-point kernel (residual and analytic Jacobian of the
// Solina cost), the LM problem over 11 parameters, and the classic and multi-scale
// drivers. The kernel runs in float over structure-of-arrays blocks so that g++
// vectorises it (see core/math/fast_math.hpp); sums are accumulated in double.
#include "sqpose/core/fit/superquadric_fit.hpp"

#include <Eigen/Geometry>
#include <algorithm>
#include <cmath>
#include <cstring>
#include <limits>

#include "internal.hpp"
#include "kernels.hpp"
#include "parameters.hpp"
#include "sqpose/core/detail/kernel_clones.hpp"
#include "sqpose/core/fit/pca.hpp"
#include "sqpose/core/math/fast_math.hpp"
#include "sqpose/core/math/order_statistics.hpp"

namespace sqpose::fit {
namespace {

// The density filter's voxel edge, in s_min (MultiscaleOptions::density_filter; measured on
// the 400-object benchmark: 2 beats 1 on both variants, and costs a quarter of the voxels).
constexpr double kDensityLeaf = 2.0;

/// The support-plane prior in normalised units: the residual lambda * support_gap.
struct PlaneTerm {
  SupportPlane plane;
  double lambda = 0.0;
  /// Cauchy's scale squared on lambda * gap (0: least squares).
  double c2 = 0.0;
};

/// The silhouette residuals (silhouette.hpp) in normalised units: lambda * D / scale at
/// each of kSilSamples fixed surface points, D the field's distance (cloud units) of the
/// point's direction outside the silhouette.
struct SilhouetteTerm {
  const SilhouetteField* field = nullptr;
  Vec3d offset = Vec3d::Zero();  ///< cloud point = offset + scale * normalised point
  double scale = 1.0;
  double lambda = 0.0;
  /// Free space in front (>= 0: on): a sample inside the silhouette more than this
  /// (cloud units) nearer than the field's nearest_depth() adds lambda * the excess / scale.
  double front_margin = -1.0;
};

constexpr int kSilEta = 6, kSilOmega = 12, kSilSamples = kSilEta * kSilOmega;

/// log |cos|, log |sin| and the signs of the sample angles (eta, omega) of the surface's
/// explicit form (Superquadric::surface_point): computed once.
struct SilAngles {
  double lce[kSilSamples], lse[kSilSamples], lco[kSilSamples], lso[kSilSamples];
  double sce[kSilSamples], sse[kSilSamples], sco[kSilSamples], sso[kSilSamples];
};

const SilAngles& sil_angles() {
  static const SilAngles table = [] {
    SilAngles t{};
    constexpr double kPi = 3.141592653589793;
    for (int i = 0; i < kSilEta; ++i)
      for (int j = 0; j < kSilOmega; ++j) {
        const int k = i * kSilOmega + j;
        const double eta = -kPi / 2 + kPi * (i + 0.5) / kSilEta, om = -kPi + 2 * kPi * (j + 0.5) / kSilOmega;
        t.lce[k] = std::log(std::abs(std::cos(eta)));
        t.lse[k] = std::log(std::abs(std::sin(eta)));
        t.lco[k] = std::log(std::abs(std::cos(om)));
        t.lso[k] = std::log(std::abs(std::sin(om)));
        t.sce[k] = std::cos(eta) < 0 ? -1.0 : 1.0;
        t.sse[k] = std::sin(eta) < 0 ? -1.0 : 1.0;
        t.sco[k] = std::cos(om) < 0 ? -1.0 : 1.0;
        t.sso[k] = std::sin(om) < 0 ? -1.0 : 1.0;
      }
    return t;
  }();
  return table;
}

/// Adds the silhouette residuals' 0.5 sum r^2 to cost and, with jtj, their normal
/// equations (tangent-space Jacobian as the kernels'). Returns sum (D / scale)^2 without
/// lambda (for the start score).
double silhouette_accumulate(const Vector& x, const SilhouetteTerm& term, Matrix* jtj, Vector* jtr, double* cost) {
  const SilAngles& A = sil_angles();
  const Mat3d R = rotation_of(x);
  const Vec3d a = x.segment<3>(kA), t = x.segment<3>(kT);
  const double e1 = x[kE1], e2 = x[kE2];
  // The signed powers of the samples' cosines and sines: those of eta depend on the row
  // i only, those of omega on the column j only (k = i kSilOmega + j).
  double C[kSilEta], S[kSilEta], Cw[kSilOmega], Sw[kSilOmega];
  for (int i = 0; i < kSilEta; ++i) {
    const int k = i * kSilOmega;
    C[i] = A.sce[k] * fastmath::fast_exp(e1 * A.lce[k]);
    S[i] = A.sse[k] * fastmath::fast_exp(e1 * A.lse[k]);
  }
  for (int j = 0; j < kSilOmega; ++j) {
    Cw[j] = A.sco[j] * fastmath::fast_exp(e2 * A.lco[j]);
    Sw[j] = A.sso[j] * fastmath::fast_exp(e2 * A.lso[j]);
  }
  // The samples' directions, then their distances in one call (a loop that vectorises),
  // then the Jacobians of the samples outside the silhouette.
  double qx[kSilSamples], qy[kSilSamples], qz[kSilSamples], cx[kSilSamples], cy[kSilSamples], cz[kSilSamples],
      izs[kSilSamples];
  double us[kSilSamples], vs[kSilSamples], Ds[kSilSamples], dus[kSilSamples], dvs[kSilSamples];
  bool seen[kSilSamples];
  for (int k = 0; k < kSilSamples; ++k) {
    const int i = k / kSilOmega, j = k % kSilOmega;
    const Vec3d q(a.x() * C[i] * Cw[j], a.y() * C[i] * Sw[j], a.z() * S[i]);
    const Vec3d sp = R * q + t;
    const Vec3d sc = term.offset + term.scale * sp;
    seen[k] = sc.z() > 1e-9;
    const double iz = seen[k] ? 1.0 / sc.z() : 0.0;
    qx[k] = q.x();
    qy[k] = q.y();
    qz[k] = q.z();
    cx[k] = sc.x();
    cy[k] = sc.y();
    cz[k] = sc.z();
    izs[k] = iz;
    us[k] = seen[k] ? sc.x() * iz : 0.0;
    vs[k] = seen[k] ? sc.y() * iz : 0.0;
  }
  term.field->distances(us, vs, kSilSamples, Ds, dus, dvs);
  double plain = 0.0;
  Matrix h = Matrix::Zero();  // the samples' J^T J, upper triangle
  const bool front = term.front_margin >= 0.0;
  for (int k = 0; k < kSilSamples; ++k) {
    if (!seen[k]) continue;
    const double D = Ds[k];
    double Dn = 0.0;
    Vec3d g;  // dr/ds' = lambda dD/ds (the scales cancel)
    if (D > 0.0) {  // outside the silhouette: the distance to it
      Dn = D / term.scale;
      if (jtj != nullptr) {
        const double du = dus[k], dv = dvs[k], iz = izs[k];
        g = term.lambda * Vec3d(du * iz, dv * iz, -(du * cx[k] + dv * cy[k]) * iz * iz);
      }
    } else if (front) {  // inside: not nearer than the surface the camera saw there
      const double near = term.field->nearest_depth(us[k], vs[k]);  // +inf: no point near
      const double excess = near - term.front_margin - cz[k];
      if (!(near < kInf) || !(excess > 0.0)) continue;
      Dn = excess / term.scale;
      g = Vec3d(0.0, 0.0, -term.lambda);
    } else {
      continue;
    }
    plain += Dn * Dn;
    if (jtj == nullptr) continue;
    const double r = term.lambda * Dn;
    const Vec3d q(qx[k], qy[k], qz[k]);
    const Vec3d Rg = R.transpose() * g;
    FitGradient J;
    for (int d = 0; d < 3; ++d) J[kA + d] = Rg[d] * q[d] / a[d];
    J[kE1] = Rg.dot(Vec3d(q.x() * A.lce[k], q.y() * A.lce[k], q.z() * A.lse[k]));
    J[kE2] = Rg.dot(Vec3d(q.x() * A.lco[k], q.y() * A.lso[k], 0.0));
    J.segment<3>(kRot) = q.cross(Rg);
    J.segment<3>(kT) = g;
    for (int c = 0; c < kParams; ++c)  // h += J J^T, the upper triangle (column c, rows <= c)
      for (int r2 = 0; r2 <= c; ++r2) h(r2, c) += J[r2] * J[c];
    *jtr += r * J;
    *cost += 0.5 * r * r;
  }
  if (jtj != nullptr) *jtj += h.selfadjointView<Eigen::Upper>();
  return plain;
}

/// The LM problem: Solina's algebraic residuals or the radial ones over a point set under
/// the loss of block_loss, with box bounds and optionally the support-plane residual.
class SolinaProblem {
 public:
  static constexpr int kParams = fit::kParams;
  using Vector = fit::Vector;
  using Matrix = fit::Matrix;

  SolinaProblem(const PointSet& set, const Vector& lower, const Vector& upper, const Loss& loss,
                const PlaneTerm* plane = nullptr, bool radial = false, double size_k = 0.0,
                const SilhouetteTerm* silhouette = nullptr)
      : set_(set), lower_(lower), upper_(upper), loss_(loss), plane_(plane), radial_(radial), size_k_(size_k),
        silhouette_(silhouette) {}

  bool linearize(const Vector& x, Matrix& jtj, Vector& jtr, double& cost) const {
    double acc[12][12];
    cost = radial_ ? normal_equations_radial(unpack_radial(x, size_k_), set_, loss_, acc)
                   : normal_equations(unpack(x, true), set_, loss_, acc);
    for (int r = 0; r < kParams; ++r) {
      for (int c = r; c < kParams; ++c) jtj(r, c) = jtj(c, r) = acc[r][c];
      jtr[r] = acc[r][11];
    }
    if (plane_ != nullptr) {  // one more residual: lambda * gap
      FitGradient g;
      const double gap = support_gap(unpack_superquadric(x), plane_->plane, g);
      double l2 = plane_->lambda * plane_->lambda;
      const double r2 = l2 * gap * gap;
      if (plane_->c2 > 0.0) {  // IRLS as the points: weight 1 / (1 + r^2 / c^2)
        cost += 0.5 * plane_->c2 * std::log1p(r2 / plane_->c2);
        l2 /= 1.0 + r2 / plane_->c2;
      } else {
        cost += 0.5 * r2;
      }
      jtj.noalias() += l2 * g * g.transpose();
      jtr += (l2 * gap) * g;
    }
    if (silhouette_ != nullptr) silhouette_accumulate(x, *silhouette_, &jtj, &jtr, &cost);
    return std::isfinite(cost) && jtj.allFinite() && jtr.allFinite();
  }

  Vector plus(const Vector& x, const Vector& dx) const {
    Vector y = x + dx;
    const Mat3d R = rotation_of(x) * Eigen::AngleAxisd(dx.segment<3>(kRot).norm(),
                                                       dx.segment<3>(kRot).norm() > 0
                                                           ? Vec3d(dx.segment<3>(kRot).normalized())
                                                           : Vec3d::UnitX()).toRotationMatrix();
    y.segment<3>(kRot) = rotation_vector(R);
    return y.cwiseMax(lower_).cwiseMin(upper_);
  }

  const Vector& lower() const { return lower_; }
  const Vector& upper() const { return upper_; }

 private:
  PointSet set_;
  Vector lower_, upper_;
  Loss loss_;
  const PlaneTerm* plane_;
  bool radial_;
  double size_k_;
  const SilhouetteTerm* silhouette_;
};

// --- set-up shared by the fits ------------------------------------------------------------

static_assert(sizeof(Vec3f) == 3 * sizeof(float), "a PointSpan is read as packed x y z floats");

/// The box of n packed points (x y z x y z ...) and whether they are all finite, over
/// 24 float lanes (8 points): one pass that vectorises.
SQPOSE_KERNEL_CLONES
bool packed_box(const float* __restrict f, std::size_t n, float (&lo)[3], float (&hi)[3]) {
  constexpr int W = 24;
  float l[W], h[W];
  std::uint32_t bad[W] = {};
  for (int k = 0; k < W; ++k) {
    l[k] = INFINITY;
    h[k] = -INFINITY;
  }
  const std::size_t m = 3 * n;
  std::size_t i = 0;
  for (; i + W <= m; i += W)
    for (int k = 0; k < W; ++k) {
      const float v = f[i + k];
      std::uint32_t bits;
      std::memcpy(&bits, &v, sizeof bits);
      bad[k] |= static_cast<std::uint32_t>((bits & 0x7f800000u) == 0x7f800000u);
      l[k] = std::min(l[k], v);
      h[k] = std::max(h[k], v);
    }
  for (int k = 0; k < 3; ++k) {
    lo[k] = INFINITY;
    hi[k] = -INFINITY;
  }
  bool finite = true;
  for (int k = 0; k < W; ++k) {
    finite = finite && bad[k] == 0;
    lo[k % 3] = std::min(lo[k % 3], l[k]);
    hi[k % 3] = std::max(hi[k % 3], h[k]);
  }
  for (; i < m; ++i) {
    finite = finite && std::isfinite(f[i]);
    lo[i % 3] = std::min(lo[i % 3], f[i]);
    hi[i % 3] = std::max(hi[i % 3], f[i]);
  }
  return finite;
}

/// Fills the workspace's SoA arrays with (p - offset) * inv from packed points.
SQPOSE_KERNEL_CLONES
void unpack_normalised(const float* __restrict f, std::size_t n, const float (&offset)[3], float inv,
                       float* __restrict x, float* __restrict y, float* __restrict z) {
  for (std::size_t i = 0; i < n; ++i) {
    x[i] = (f[3 * i] - offset[0]) * inv;
    y[i] = (f[3 * i + 1] - offset[1]) * inv;
    z[i] = (f[3 * i + 2] - offset[2]) * inv;
  }
}

/// Copies the finite points into the workspace, normalised: (p - offset) / scale with
/// offset the box centre and scale the largest half-extent.
Status load_cloud(PointSpan cloud, FitWorkspace& ws, std::size_t& finite) {
  if (cloud.size() > capacity::kMaxCloudPoints)
    return Status(Errc::capacity_exceeded, "cloud has more points than capacity::kMaxCloudPoints");
  const float* packed = cloud.empty() ? nullptr : cloud.data()->data();
  float lo[3], hi[3];
  std::size_t n = cloud.size();
  if (!packed_box(packed, n, lo, hi)) {
    // Some points are not finite: compact the finite ones (scalar), then normalise them
    // in place below.
    for (int k = 0; k < 3; ++k) {
      lo[k] = INFINITY;
      hi[k] = -INFINITY;
    }
    n = 0;
    for (const Vec3f& p : cloud) {
      if (!is_finite(p)) continue;
      ws.x[n] = p.x();
      ws.y[n] = p.y();
      ws.z[n] = p.z();
      for (int k = 0; k < 3; ++k) {
        lo[k] = std::min(lo[k], p[k]);
        hi[k] = std::max(hi[k], p[k]);
      }
      ++n;
    }
    packed = nullptr;
  }
  finite = ws.n = n;
  if (n < static_cast<std::size_t>(kParams))
    return Status(Errc::too_few_points, n == 0 ? "cloud has no finite point"
                                               : "fewer finite points than the 11 parameters");
  // The offset is rounded to float and kept exactly: p - offset is then nearly exact
  // (Sterbenz) even for far-away clouds, and the fit's pose maps back with the same value.
  float off[3];
  float half = 0.0f;
  for (int k = 0; k < 3; ++k) {
    off[k] = static_cast<float>(0.5 * (static_cast<double>(lo[k]) + hi[k]));
    half = std::max(half, static_cast<float>(0.5 * (static_cast<double>(hi[k]) - lo[k])));
  }
  if (!(half > 0.0f) || !std::isfinite(half)) return Status(Errc::degenerate, "all points coincide");
  ws.offset = Vec3d(off[0], off[1], off[2]);
  ws.scale = half;
  const float inv = 1.0f / half;
  if (packed != nullptr) {
    unpack_normalised(packed, n, off, inv, ws.x, ws.y, ws.z);
  } else {
    for (std::size_t i = 0; i < n; ++i) {
      ws.x[i] = (ws.x[i] - off[0]) * inv;
      ws.y[i] = (ws.y[i] - off[1]) * inv;
      ws.z[i] = (ws.z[i] - off[2]) * inv;
    }
  }
  // The same float operations map the box (they are monotonic), so it bounds every
  // normalised point exactly.
  for (int k = 0; k < 3; ++k) {
    ws.box_lo[k] = (lo[k] - off[k]) * inv;
    ws.box_hi[k] = (hi[k] - off[k]) * inv;
  }
  return {};
}

/// Bounds and the PCA starts (each principal axis as z in turn) in normalised units.
struct Start {
  std::size_t set_aside = 0;  ///< sample points the density filter set aside
  Pca pca;
  double max_extent = 0.0;  ///< robust largest extent (normalised units)
  Vector starts[3];
  Vector lower[3], upper[3];  ///< each start's box (sizes bounded along its own axes)
};

/// The density filter of the start (MultiscaleOptions::density_filter), in normalised units.
struct StartFilter {
  double ratio = 0.0;
  float leaf = 0.0f;
  Vec3f origin = Vec3f::Zero();
  VoxelGrid::Box box{};  ///< bounds every point
};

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
      ws.sample[k][j] = pr[k];
      ws.sample[3 + k][j] = p[k];
    }
  }
  const std::size_t lo_i = static_cast<std::size_t>(q * static_cast<double>(m - 1));
  for (int k = 0; k < 6; ++k) {
    float lo, hi;
    tail_order_statistics(ws.sample[k], m, lo_i, lo, hi);
    if (k < 3) {
      pca_lo[k] = lo;
      pca_hi[k] = hi;
    } else {
      box_lo[k - 3] = lo;
      box_hi[k - 3] = hi;
    }
  }
}

/// MultiscaleOptions::density_filter on the start's sample (x, y, z)[0, n): keeps, in
/// place and in order, the points whose `leaf` voxel and its 26 neighbours hold at least
/// `ratio` times the median of that count over the sample. Returns how many it kept
/// (all when the grid does not fit its capacity at this leaf).
std::size_t keep_dense(FitWorkspace& ws, float* x, float* y, float* z, std::size_t n, const StartFilter& f) {
  VoxelGrid& g = ws.fine;  // scratch here: the scales build it again
  if (!g.build({x, n}, {y, n}, {z, n}, f.leaf, f.origin, &f.box).ok()) return n;
  g.neighbourhood_counts({ws.density, g.size()});
  // Scratch: the scale weights and the evaluation set, unused until the scales run.
  static_assert(capacity::kPcaSamples <= capacity::kMaxVoxels);
  float* d = ws.sw;
  for (std::size_t i = 0; i < n; ++i) {
    const std::size_t v = g.find(Vec3f(x[i], y[i], z[i]));  // always found: the grid holds them
    d[i] = v < g.size() ? static_cast<float>(ws.density[v]) : 0.0f;
  }
  float* copy = ws.ex;
  std::copy(d, d + n, copy);
  std::nth_element(copy, copy + n / 2, copy + n);
  const double threshold = f.ratio * copy[n / 2];
  std::size_t kept = 0;
  for (std::size_t i = 0; i < n; ++i) {
    if (!(d[i] >= threshold)) continue;
    x[kept] = x[i];
    y[kept] = y[i];
    z[kept] = z[i];
    ++kept;
  }
  return kept;
}

Result<Start> make_starts(FitWorkspace& ws, const FitBounds& b, const StartFilter* filter) {
  if (!(b.e_min > 0.0) || !(b.e_max >= b.e_min) || !(b.size_min_fraction > 0.0) ||
      !(b.size_margin_fraction >= 0.0))
    return unexpected(Errc::invalid_argument, "invalid fit bounds");
  // PCA of an even subsample of at most kPcaSamples points (copied into the scale-set
  // arrays, unused until the scales run): a start needs the axes, not every point's vote.
  std::size_t m = std::min(ws.n, capacity::kPcaSamples);
  const float *px = ws.x, *py = ws.y, *pz = ws.z;
  if (m < ws.n || filter != nullptr) {
    for (std::size_t j = 0; j < m; ++j) {
      const std::size_t i = j * ws.n / m;
      ws.sx[j] = ws.x[i];
      ws.sy[j] = ws.y[i];
      ws.sz[j] = ws.z[i];
    }
    px = ws.sx;
    py = ws.sy;
    pz = ws.sz;
  }
  Start s;
  if (filter != nullptr) {
    const std::size_t kept = keep_dense(ws, ws.sx, ws.sy, ws.sz, m, *filter);
    s.set_aside = m - kept;
    m = kept;
  }
  auto pca_r = compute_pca({px, m}, {py, m}, {pz, m});
  if (!pca_r) return unexpected(pca_r.error());
  s.pca = *pca_r;
  Vec3d pca_lo, pca_hi, lo, hi;
  // The extents from the whole cloud, or from the filtered sample.
  const bool sampled = filter != nullptr;
  robust_extents(ws, sampled ? px : ws.x, sampled ? py : ws.y, sampled ? pz : ws.z, sampled ? m : ws.n, s.pca,
                 std::clamp(b.extent_quantile, 0.0, 0.49), pca_lo, pca_hi, lo, hi);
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

FitResult finish(const Vector& x, const FitWorkspace& ws) {
  FitResult r;
  Superquadric sq = unpack_superquadric(x);
  sq.a *= ws.scale;
  sq.t = sq.t * ws.scale + ws.offset;
  r.superquadric = sq;
  return r;
}

double mean_algebraic(const Vector& x, const PointSet& s) {
  if (s.n == 0) return 0.0;
  return loss_sum(unpack(x, false), s, Loss{}) / static_cast<double>(s.n);
}

/// What a fit minimises beyond Solina's residuals: the robust loss (Cauchy with scale c
/// on the algebraic residual u = F^e1 - 1; 0: least squares) and the support-plane prior
/// (normalised units).
struct Objective {
  double c = 0.0;
  bool plane = false;
  SupportPlane support{};
  double plane_weight = 0.0;
  /// The radial residual instead of the algebraic one: under a Gaussian-uniform mixture
  /// (sigma, and kappa as in Loss), or (size_k > 0) times the size factor abar^size_k
  /// under the Cauchy loss of scale c (in u's units, as the algebraic one: c abar / 2 as a
  /// distance), the plane gap under the same loss.
  bool radial = false;
  double size_k = 0.0;
  double sigma = 0.0;
  double kappa = 0.0;
  /// The silhouette residuals (field == nullptr: none), with their weight.
  SilhouetteTerm silhouette{};
  double silhouette_weight = 0.0;
};

Loss mixture_loss(const Objective& ob) {
  return Loss{0.0f, static_cast<float>(2.0 * ob.sigma * ob.sigma), static_cast<float>(ob.kappa)};
}

/// The loss of the radial residual without its size factor: the mixture, or (size_k > 0)
/// Cauchy's with u's scale c as a distance on a solid of mean semi-axis abar (u ~ 2 delta /
/// abar).
Loss radial_loss(const Vector& x, const Objective& ob) {
  if (ob.size_k == 0.0) return mixture_loss(ob);
  const double abar = mean_semi_axis(x);
  const float c = static_cast<float>(0.5 * ob.c * abar);
  return Loss{c * c};
}

/// A point lying delta off the surface of a solid with mean semi-axis abar has
/// u ~ 2 delta / abar: the prior's gap, in those units, for one point.
double plane_u(const Vector& x, const Objective& ob, double gap) {
  const double abar = mean_semi_axis(x);
  return ob.plane_weight * 2.0 * gap / abar;
}

/// The score that compares starts, free of the size factors so that it compares solids
/// of different sizes: sum w rho(u) (radial: rho(r)), plus the prior as set.n points with
/// the gap's u (radial: the gap; sized: under the points' loss, as in the solves). The
/// sized residual's score measures each candidate in distances with the Cauchy scale of
/// its own size (c abar / 2), so of two candidates that fit alike it prefers the smaller
/// (the score grows about as abar^2): part of that residual's smallest-solid prior, and
/// measured better than a size-free score (the same divided by (abar / 2)^2: 120 objects
/// of seed 808 with outliers 1.33 -> 1.60 mm, 200 of seed 909 clean 1.29 -> 1.46 mm).
double score(const Vector& x, const PointSet& set, const Objective& ob) {
  if (ob.radial) {
    // Radial residuals are distances: a gap of delta weighs like every point delta off.
    const Loss loss = radial_loss(x, ob);
    double sc = loss_sum_radial(unpack(x, false), set, loss);
    if (ob.plane) {
      const double g = support_gap(unpack_superquadric(x), ob.support), w2 = ob.plane_weight * ob.plane_weight;
      const double c2 = loss.c2;
      sc += static_cast<double>(set.n) * w2 * (ob.size_k != 0.0 && c2 > 0.0 ? c2 * std::log1p(g * g / c2) : g * g);
    }
    if (ob.silhouette.field != nullptr)
      sc += static_cast<double>(set.n) / kSilSamples * ob.silhouette_weight * ob.silhouette_weight *
            silhouette_accumulate(x, ob.silhouette, nullptr, nullptr, nullptr);
    return sc;
  }
  double sc = loss_sum(unpack(x, false), set, Loss{static_cast<float>(ob.c * ob.c)});
  if (ob.plane) {
    const double u = plane_u(x, ob, support_gap(unpack_superquadric(x), ob.support));
    sc += static_cast<double>(set.n) * u * u;
  }
  if (ob.silhouette.field != nullptr) {
    const double abar = mean_semi_axis(x);
    const double k = 2.0 * ob.silhouette_weight / abar;  // delta -> u, as plane_u
    sc += static_cast<double>(set.n) / kSilSamples * k * k *
          silhouette_accumulate(x, ob.silhouette, nullptr, nullptr, nullptr);
  }
  return sc;
}

/// One LM solve on `set` from x within [lower, upper]. The Cauchy scale on r = vol u and
/// the prior's weight are fixed for the solve at the start's vol and size, so the cost LM
/// sees is consistent.
lm::Summary solve_set(const PointSet& set, const Vector& lower, const Vector& upper, Vector& x,
                      const lm::Options& lmo, const Objective& ob, int& iterations) {
  const double vol = std::sqrt(x[kA] * x[kA + 1] * x[kA + 2]);
  const float cauchy = static_cast<float>(ob.c * vol);
  const double root_n = std::sqrt(static_cast<double>(set.n));
  // The radial residual's size factor at the start (1 without one).
  const double rvol = size_factor(x, ob.size_k);
  // Algebraic: r = lambda gap with lambda^2 gap^2 = set.n (vol u)^2 (each weight has mean
  // 1); radial: lambda^2 gap^2 = set.n (rvol gap)^2 weight^2.
  PlaneTerm plane{ob.support, ob.radial ? root_n * rvol * ob.plane_weight : root_n * vol * plane_u(x, ob, 1.0)};
  Loss loss = ob.radial ? radial_loss(x, ob) : Loss{cauchy * cauchy};
  if (ob.radial && ob.size_k != 0.0) {
    loss.c2 *= static_cast<float>(rvol * rvol);
    // The gap under the points' loss: a gap of delta costs what every point delta off
    // does. Least squares on it made the prior a hard constraint (far above the points'
    // bounded loss) that the solves met by shrinking the solid.
    plane.c2 = static_cast<double>(set.n) * ob.plane_weight * ob.plane_weight * loss.c2;
  }
  // Silhouette: each of the samples weighs 1/kSilSamples of the points (see
  // MultiscaleOptions::silhouette), in the residual's units.
  SilhouetteTerm sil = ob.silhouette;
  const double per_sample = root_n / std::sqrt(static_cast<double>(kSilSamples)) * ob.silhouette_weight;
  const double abar = mean_semi_axis(x);
  sil.lambda = ob.radial ? per_sample * rvol : per_sample * vol * 2.0 / abar;  // delta -> vol u, as plane_u
  SolinaProblem problem(set, lower, upper, loss, ob.plane ? &plane : nullptr, ob.radial, ob.size_k,
                        sil.field != nullptr ? &sil : nullptr);
  Vector y = x;
  lm::Summary sum = lm::solve(problem, y, lmo);
  iterations += sum.iterations;
  if (sum.termination == lm::Termination::evaluation_failed || !y.allFinite()) {
    sum.termination = lm::Termination::evaluation_failed;
    return sum;
  }
  x = y;
  return sum;
}

/// The solves from each of the three starts on `set`, their scores (kInf: not solved) and
/// the starts ordered by score, ties to the lower index.
struct StartSolves {
  Vector x[3];
  lm::Termination term[3];
  double score[3];
  int order[3] = {0, 1, 2};
};

StartSolves solve_starts(const Start& st, const PointSet& set, const lm::Options& lmo, const Objective& rb,
                         int& iterations) {
  StartSolves r;
  // The short start solves skip the silhouette (it costs more than they gain); the score
  // that ranks them counts it.
  Objective solve_ob = rb;
  solve_ob.silhouette.field = nullptr;
  for (int k = 0; k < 3; ++k) {
    r.x[k] = st.starts[k];
    r.term[k] = solve_set(set, st.lower[k], st.upper[k], r.x[k], lmo, solve_ob, iterations).termination;
    r.score[k] = r.term[k] == lm::Termination::evaluation_failed ? kInf : score(r.x[k], set, rb);
    if (!(r.score[k] < kInf)) r.score[k] = kInf;  // NaN ranks last
  }
  // An insertion sort: std::stable_sort allocates.
  for (int a = 1; a < 3; ++a)
    for (int b = a; b > 0 && r.score[r.order[b]] < r.score[r.order[b - 1]]; --b) std::swap(r.order[b], r.order[b - 1]);
  return r;
}

/// Runs the solve from each start on `set`; returns the best parameters (lowest score)
/// and sets `which` to the start they came from.
Vector best_of_starts(const Start& st, const PointSet& set, const lm::Options& lmo, const Objective& rb,
                      int& iterations, lm::Termination& termination, bool& any_solved, int& which) {
  const StartSolves r = solve_starts(st, set, lmo, rb, iterations);
  which = r.order[0];
  any_solved = r.score[which] < kInf;
  if (!any_solved) {
    which = 0;
    return st.starts[0];
  }
  termination = r.term[which];
  return r.x[which];
}

}  // namespace

}  // namespace sqpose::fit

namespace sqpose {

double evaluation_error(const Superquadric& sq, const FitWorkspace& ws) {
  using namespace fit;
  if (ws.ne == 0 || !(ws.scale > 0.0)) return std::numeric_limits<double>::quiet_NaN();
  Superquadric q = sq;  // into the fit's normalised units
  q.a = sq.a / ws.scale;
  q.t = (sq.t - ws.offset) / ws.scale;
  return mean_algebraic(pack(q), PointSet{ws.ex, ws.ey, ws.ez, ws.ne, ws.ew_used ? ws.ew : nullptr});
}

Result<FitResult> fit_classic(PointSpan cloud, const ClassicOptions& options, FitWorkspace& ws) {
  using namespace fit;
  ws.ne = 0;  // no evaluation set (evaluation_error)
  std::size_t finite = 0;
  SQPOSE_TRY(load_cloud(cloud, ws, finite));
  auto st = make_starts(ws, options.bounds, nullptr);
  if (!st) return unexpected(st.error());
  const PointSet all{ws.x, ws.y, ws.z, ws.n};
  int iterations = 0;
  lm::Termination term = lm::Termination::evaluation_failed;
  bool solved = false;
  int which = 0;
  const Objective rb{options.robust_scale};
  const Vector x = best_of_starts(*st, all, options.lm, rb, iterations, term, solved, which);
  if (!solved) return unexpected(Errc::numerical_failure, "no start could be evaluated");
  FitResult r = finish(x, ws);
  r.error = mean_algebraic(x, all);
  r.points_in = cloud.size();
  r.points_finite = finite;
  r.points_used = ws.n;
  r.scales_used = 1;
  r.iterations = iterations;
  r.termination = term;
  return r;
}

Result<FitResult> fit_multiscale(PointSpan cloud, const MultiscaleOptions& o, FitWorkspace& ws) {
  using namespace fit;
  ws.ne = 0;  // until this cloud's evaluation set is built (evaluation_error)
  if (!(o.s_min > 0.0) || !(o.s_max >= o.s_min) || o.scales < 1 ||
      o.scales > static_cast<int>(capacity::kMaxScales) || !(o.tau >= 0.0))
    return unexpected(Errc::invalid_argument, "need 0 < s_min <= s_max, 1 <= scales <= kMaxScales, tau >= 0");
  const PlanePrior& prior = o.support;
  const double normal_length = prior.plane.normal.norm();
  if (prior.enabled && (!(normal_length > 0.0) || !std::isfinite(normal_length) ||
                        !std::isfinite(prior.plane.d) || !(prior.weight >= 0.0) || !std::isfinite(prior.weight)))
    return unexpected(Errc::invalid_argument, "support plane needs a finite non-zero normal, finite d and weight >= 0");
  if (!(o.density_filter >= 0.0 && o.density_filter <= 1.0))
    return unexpected(Errc::invalid_argument, "density_filter must be in [0, 1]");
  if (!(o.start_leaf_factor >= 1.0) || !std::isfinite(o.start_leaf_factor))
    return unexpected(Errc::invalid_argument, "start_leaf_factor must be finite and >= 1");
  std::size_t finite = 0;
  SQPOSE_TRY(load_cloud(cloud, ws, finite));
  auto st = make_starts(ws, o.bounds, nullptr);
  if (!st) return unexpected(st.error());

  // Voxel sizes in normalised units. The normalised cloud lies in [-1, 1]^3 (up to
  // rounding, hence the margin of the lattice origin).
  const Vec3f origin(-1.001f, -1.001f, -1.001f);
  const double inv_scale = 1.0 / ws.scale;
  // The normalised points are finite and inside their box.
  const VoxelGrid::Box box{ws.box_lo.cast<float>(), ws.box_hi.cast<float>()};
  // Small objects: the coarsest voxel is at most relative_s_max of the object's size (in
  // cloud units), and s_min at most a third of that, so every scale sees the shape.
  double s_max = o.s_max, s_min = o.s_min;
  auto set_leaves = [&] {
    s_max = o.s_max;
    s_min = o.s_min;
    if (o.relative_s_max > 0.0) {
      s_max = std::min(s_max, o.relative_s_max * st->max_extent * ws.scale);
      s_min = std::min(s_min, s_max / 3.0);
    }
  };
  set_leaves();
  if (o.density_filter > 0.0) {
    // The start again, from the sample without its sparse points, and the voxel sizes
    // of that start's extent.
    const StartFilter filter{o.density_filter, static_cast<float>(kDensityLeaf * s_min * inv_scale), origin, box};
    st = make_starts(ws, o.bounds, &filter);
    if (!st) return unexpected(st.error());
    set_leaves();
  }
  Objective rb{o.robust_scale};
  rb.radial = o.residual == Residual::radial || o.residual == Residual::sized_radial;
  if (o.residual == Residual::sized_radial) {
    if (!(o.size_exponent > 0.0) || !std::isfinite(o.size_exponent))
      return unexpected(Errc::invalid_argument, "size_exponent must be finite and > 0");
    rb.size_k = o.size_exponent;
  }
  const bool mixture = rb.radial && rb.size_k == 0.0;
  if (o.silhouette && o.silhouette_weight > 0.0 && ws.silhouette.build(ws.x, ws.y, ws.z, ws.n, ws.offset, ws.scale, o.occluded, o.free_space)) {
    rb.silhouette = SilhouetteTerm{&ws.silhouette, ws.offset, ws.scale, 0.0};
    if (o.free_space) rb.silhouette.front_margin = o.free_space_margin * ws.silhouette.depth();
    rb.silhouette_weight = o.silhouette_weight;
  }
  if (mixture && !(o.outlier_prior >= 0.0 && o.outlier_prior < 1.0))
    return unexpected(Errc::invalid_argument, "outlier_prior must be in [0, 1)");
  if (!(o.silhouette_weight >= 0.0) || !std::isfinite(o.silhouette_weight))
    return unexpected(Errc::invalid_argument, "silhouette_weight must be finite and >= 0");
  if (!(o.free_space_margin >= 0.0) || !std::isfinite(o.free_space_margin))
    return unexpected(Errc::invalid_argument, "free_space_margin must be finite and >= 0");
  // The plane in cloud units (unit normal) and in normalised ones: p = offset + scale p'.
  SupportPlane plane{};
  if (prior.enabled) {
    plane = {prior.plane.normal / normal_length, prior.plane.d / normal_length};
    rb.plane = true;
    rb.support = {plane.normal, plane.height(ws.offset) / ws.scale};
    rb.plane_weight = prior.weight;
    // The object must stand on the plane: its lowest points (the 2 % quantile of the
    // heights, on an even subsample) at most a quarter of its largest extent below the
    // plane and at most one extent above it (its bottom may be hidden). A plane elsewhere
    // would pull the solid to it and wreck the fit.
    const std::size_t m = std::min(ws.n, capacity::kQuantileSamples);
    float* h = ws.sample[0];
    for (std::size_t j = 0; j < m; ++j) {
      const std::size_t i = j * ws.n / m;
      h[j] = static_cast<float>(rb.support.height(Vec3d(ws.x[i], ws.y[i], ws.z[i])));
    }
    const std::size_t lo_i = static_cast<std::size_t>(0.02 * static_cast<double>(m - 1));
    float h_lo, h_hi;
    tail_order_statistics(h, m, lo_i, h_lo, h_hi);
    const double lowest = h_lo / st->max_extent;
    if (!(lowest >= -0.25 && lowest <= 1.0))
      return unexpected(Errc::invalid_argument, lowest < 0.0 ? "the object's points lie below the support plane"
                                                             : "the support plane is too far below the object");
  }

  // The evaluation set of eq. 4: the s_min voxel centroids, the same at every scale so the
  // errors compare. If they exceed the capacity the voxel is doubled until they fit.
  double s_eval = s_min;
  for (;;) {
    const Status vs = ws.fine.build({ws.x, ws.n}, {ws.y, ws.n}, {ws.z, ws.n},
                                    static_cast<float>(s_eval * inv_scale), origin, &box);
    if (vs.ok()) break;
    if (vs.code() != Errc::capacity_exceeded && vs.code() != Errc::out_of_range) return unexpected(vs.error());
    s_eval *= 2.0;
  }
  // An even subsample of at most kMaxEvalPoints of them measures the error as well, for
  // less (the centroids come in scan order, so a stride spreads them over the object);
  // only those centroids are computed.
  const std::size_t voxels = ws.fine.size();
  if (voxels > capacity::kMaxEvalPoints) {
    const std::size_t m = capacity::kMaxEvalPoints;
    for (std::size_t j = 0; j < m; ++j) {
      const Vec3f c = ws.fine.centroid(j * voxels / m);
      ws.ex[j] = c.x();
      ws.ey[j] = c.y();
      ws.ez[j] = c.z();
    }
    ws.ne = m;
  } else {
    ws.ne = voxels;
    ws.fine.centroids({ws.ex, ws.ne}, {ws.ey, ws.ne}, {ws.ez, ws.ne});
  }
  if (o.count_weights && o.eval_weights && ws.ne > 0) {
    // As the scales' voxels: each centroid weighs the points it holds (mean 1), so eq. 4
    // and the scores are per point of the cloud, and a voxel holding one stray point
    // weighs as little there as in the solves.
    const std::size_t m = ws.ne;
    double total = 0.0;
    for (std::size_t j = 0; j < m; ++j) {
      ws.ew[j] = static_cast<float>(ws.fine.points_in(j * voxels / m));  // the centroids' voxels
      total += ws.ew[j];
    }
    const float inv_mean = static_cast<float>(static_cast<double>(m) / total);
    for (std::size_t j = 0; j < m; ++j) ws.ew[j] *= inv_mean;
  }
  ws.ew_used = o.count_weights && o.eval_weights;
  const PointSet eval_set{ws.ex, ws.ey, ws.ez, ws.ne, ws.ew_used ? ws.ew : nullptr};

  // The candidates that go through the scales: the keep_starts best of the three PCA
  // starts after their short solves at the first usable scale (by the start score), each
  // warm-started from scale to scale and stopped by its own eq. 4 change; the one with
  // the best score on the evaluation set wins. e0 of a candidate is its PCA start's error.
  struct Candidate {
    Vector x;
    int which = 0;
    double e_prev = kInf;
    bool done = false;
    int used = 0;
    std::size_t points_used = 0;
    lm::Termination term = lm::Termination::evaluation_failed;
    double sigma_hat = 0.0;  // radial: the mixture's sigma from its last E-step (normalised)
  };
  const int keep = std::clamp(o.keep_starts, 1, 3);
  Candidate cand[3];
  int n_cand = 0;
  Vector x = st->starts[0];
  int which = 0;
  double e_prev = kInf;

  int iterations = 0;
  lm::Termination term = lm::Termination::evaluation_failed;
  const double delta = (s_max - s_min) / o.scales;
  int used = 0;
  std::size_t points_used = 0;
  // Radial: the mixture at scale s for a candidate's sigma estimate: never below a
  // quarter of the voxel (centroids of coarse voxels sit that far off a curved surface);
  // the uniform part spread over twice the object's extent.
  auto set_mixture = [&](double s_norm, double sigma_hat) {
    const double floor = 0.25 * s_norm;
    rb.sigma = std::max(sigma_hat > 0.0 ? sigma_hat : 2.0 * floor, floor);
    const double w = o.outlier_prior;
    rb.kappa = w / (1.0 - w) * std::sqrt(2.0 * 3.141592653589793) * rb.sigma / (2.0 * st->max_extent);
  };
  double s_last = s_max;
  // The voxel set of edge s (cloud units) from the fine grid into ws.sx, ws.sy, ws.sz
  // (and its weights into ws.sw).
  auto load_set = [&](double s) -> Status {
    SQPOSE_TRY(ws.coarse.build_from(ws.fine, static_cast<float>(s * inv_scale), origin));
    ws.ns = ws.coarse.size();
    ws.coarse.centroids({ws.sx, ws.ns}, {ws.sy, ws.ns}, {ws.sz, ws.ns});
    if (o.count_weights && ws.ns > 0) {
      // Each voxel weighs as many points as it holds (normalised to mean 1), so an
      // isolated flying pixel does not weigh like a dense patch of surface.
      const double mean = static_cast<double>(ws.n) / static_cast<double>(ws.ns);
      for (std::size_t v = 0; v < ws.ns; ++v) ws.sw[v] = static_cast<float>(ws.coarse.points_in(v) / mean);
    }
    return {};
  };
  lm::Options short_lm = o.lm;
  short_lm.max_iterations = std::min(o.start_iterations, o.lm.max_iterations);
  // The short start solves on the set in ws.sx.. (voxel edge s, cloud units).
  auto solve_starts_here = [&](double s) {
    if (mixture) set_mixture(s * inv_scale, 0.0);
    return solve_starts(*st, PointSet{ws.sx, ws.sy, ws.sz, ws.ns, o.count_weights ? ws.sw : nullptr}, short_lm, rb,
                        iterations);
  };
  for (int i = 1; i <= o.scales; ++i) {
    // Scale i: s_i = s_max - (i - 1) delta, never finer than the evaluation set.
    const double s_i = std::max(s_max - (i - 1) * delta, s_eval);
    // The first usable scale starts with a short solve from each of the three PCA starts,
    // on the coarser start set when that has voxels enough: built and solved on first,
    // then this scale's own set (a start set the grid cannot build, e.g. an edge beyond
    // float, counts as too few). The start score that ranks them (which matters with
    // keep_starts < 3) is then on the coarser set too.
    StartSolves r;
    const double s_start = s_i * o.start_leaf_factor;
    const bool coarse_start = n_cand == 0 && o.start_leaf_factor > 1.0 && load_set(s_start).ok() &&
                              ws.ns >= MultiscaleOptions::kMinStartVoxels;
    if (coarse_start) r = solve_starts_here(s_start);
    if (const Status vs = load_set(s_i); !vs.ok()) return unexpected(vs.error());
    if (ws.ns < static_cast<std::size_t>(kParams)) continue;  // too coarse for this object
    const PointSet set{ws.sx, ws.sy, ws.sz, ws.ns, o.count_weights ? ws.sw : nullptr};
    s_last = s_i;
    if (n_cand == 0) {
      if (!coarse_start) r = solve_starts_here(s_i);
      for (int j = 0; j < keep; ++j) {
        const int k = r.order[j];
        if (!(r.score[k] < kInf)) break;
        Candidate& c = cand[n_cand++];
        c.x = r.x[k];
        c.which = k;
        c.term = r.term[k];
        c.e_prev = mean_algebraic(st->starts[k], eval_set);
      }
      if (n_cand == 0) continue;
    }
    bool any_left = false;
    for (int j = 0; j < n_cand; ++j) {
      Candidate& c = cand[j];
      if (c.done) continue;
      if (mixture) set_mixture(s_i * inv_scale, c.sigma_hat);
      Vector y = c.x;
      const lm::Summary sum = solve_set(set, st->lower[c.which], st->upper[c.which], y, o.lm, rb, iterations);
      if (sum.termination == lm::Termination::evaluation_failed) {
        any_left = true;
        continue;
      }
      c.x = y;
      c.term = sum.termination;
      ++c.used;
      c.points_used = ws.ns;
      if (mixture) {  // E-step: sigma^2 = posterior-weighted mean r^2
        double wpr2 = 0.0, wp = 0.0;
        radial_posterior_moments(unpack(c.x, false), set, mixture_loss(rb), wpr2, wp);
        if (wp > 0.0 && std::isfinite(wpr2)) c.sigma_hat = std::sqrt(wpr2 / wp);
      }
      const double e_i = mean_algebraic(c.x, eval_set);
      c.done = std::abs(c.e_prev - e_i) < o.tau;
      c.e_prev = e_i;
      any_left = any_left || !c.done;
    }
    if (n_cand > 1 && o.prune_ratio > 0.0) {
      // Candidates far behind the best on this scale's set stop here.
      double sc[3], best_sc = kInf;
      for (int j = 0; j < n_cand; ++j) {
        sc[j] = cand[j].used > 0 ? score(cand[j].x, set, rb) : kInf;
        best_sc = std::min(best_sc, sc[j]);
      }
      int kept = 0;
      for (int j = 0; j < n_cand; ++j)
        if (sc[j] <= o.prune_ratio * best_sc) cand[kept++] = cand[j];
      n_cand = kept;
      any_left = false;
      for (int j = 0; j < n_cand; ++j) any_left = any_left || !cand[j].done;
    }
    if (!any_left) break;
  }
  if (n_cand > 0) {
    // The winner: the best score on the evaluation set (one candidate: itself).
    int best = 0;
    if (n_cand > 1) {
      double best_score = kInf;
      double sigma_min = kInf;
      for (int j = 0; j < n_cand; ++j) sigma_min = std::min(sigma_min, cand[j].sigma_hat);
      if (mixture) set_mixture(s_last * inv_scale, sigma_min);
      for (int j = 0; j < n_cand; ++j) {
        if (cand[j].used == 0) continue;
        const double sc = score(cand[j].x, eval_set, rb);
        if (sc < best_score) {
          best_score = sc;
          best = j;
        }
      }
    }
    const Candidate& c = cand[best];
    if (c.used > 0) {
      x = c.x;
      which = c.which;
      e_prev = c.e_prev;
      used = c.used;
      points_used = c.points_used;
      term = c.term;
    }
  }
  if (used == 0) {
    // Even the finest scale had fewer voxels than parameters (a tiny object): fit the
    // evaluation set, or every point when even that is too small.
    const PointSet all{ws.x, ws.y, ws.z, ws.n};
    const PointSet& set = ws.ne >= static_cast<std::size_t>(kParams) ? eval_set : all;
    bool solved = false;
    x = best_of_starts(*st, set, o.lm, rb, iterations, term, solved, which);
    if (!solved) return unexpected(Errc::numerical_failure, "no start could be evaluated");
    used = 1;
    points_used = set.n;
    e_prev = mean_algebraic(x, eval_set);
  }
  FitResult r = finish(x, ws);
  r.error = e_prev;
  if (prior.enabled) {
    lift_onto(r.superquadric, plane);  // never below the support
    r.error = evaluation_error(r.superquadric, ws);  // of the solid returned, lifted or not
  }
  r.points_in = cloud.size();
  r.points_finite = finite;
  r.points_set_aside = st->set_aside;
  r.points_used = points_used;
  r.scales_used = used;
  r.iterations = iterations;
  r.termination = term;
  return r;
}

}  // namespace sqpose

namespace sqpose::internal {

double silhouette_cost(const Superquadric& sq, const SilhouetteField& field, const Vec3d& offset, double scale,
                       double lambda, double front_margin, FitGradient* gradient) {
  using namespace fit;
  const SilhouetteTerm term{&field, offset, scale, lambda, front_margin};
  Matrix jtj = Matrix::Zero();
  Vector jtr = Vector::Zero();
  double cost = 0.0;
  silhouette_accumulate(pack(sq), term, &jtj, &jtr, &cost);
  if (gradient != nullptr) *gradient = jtr;
  return cost;
}

}  // namespace sqpose::internal
