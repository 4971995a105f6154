// SPDX-License-Identifier: BSD-3-Clause
// The table plane (scene.hpp: find_table_plane): RANSAC on a lattice of the frame's
// pixels, least-squares refinements, the inliers' hull and the see-through test, then the
// labelling pass over every pixel. Every buffer is in the SceneWorkspace; nothing here
// allocates.
#include "sqpose/core/scene/scene.hpp"

#include "scene_internal.hpp"
#include "sqpose/core/detail/kernel_clones.hpp"

#include <Eigen/Eigenvalues>
#include <Eigen/Geometry>
#include <algorithm>
#include <cmath>
#include <cstring>
#include <limits>
#include <numbers>

namespace sqpose::scene {
namespace {

using internal::cross2;
using internal::inside_hull;
using internal::kNaN;
using internal::validate_view;

/// SplitMix64 (Steele, Lea & Flood 2014): a tiny deterministic generator for RANSAC.
class SplitMix {
 public:
  explicit SplitMix(std::uint64_t seed) : s_(seed) {}
  std::uint64_t next() {
    std::uint64_t x = (s_ += 0x9E3779B97F4A7C15ull);
    x = (x ^ (x >> 30)) * 0xBF58476D1CE4E5B9ull;
    x = (x ^ (x >> 27)) * 0x94D049BB133111EBull;
    return x ^ (x >> 31);
  }
  /// Uniform in [0, n) (n small: the modulo bias is below 2^-40).
  std::size_t below(std::size_t n) { return static_cast<std::size_t>(next() % n); }

 private:
  std::uint64_t s_;
};

inline float band(double a, double b, float z) { return static_cast<float>(a + b * double(z) * double(z)); }

/// A pixel with a reading: finite and in front of the camera.
inline bool valid_point(const Vec3f& q) { return is_finite(q) && q.z() > 0.0f; }

/// Labels and heights of a frame without a plane: invalid or background; counts the valid.
void label_without_plane(const Vec3f* p, std::size_t n, SceneWorkspace& ws) {
  std::size_t valid = 0;
  for (std::size_t i = 0; i < n; ++i) {
    const bool ok = valid_point(p[i]);
    ws.label[i] = ok ? kLabelBackground : kLabelInvalid;
    ws.height[i] = kNaN;
    valid += ok;
  }
  ws.valid_points = valid;
}

/// The plane and bands of the labelling pass (find_table_plane's last step).
struct LabelBands {
  float nx, ny, nz, d;  ///< the plane: height = n . q + d
  float pa, pb;         ///< plane inlier band: |height| < pa + pb z^2
  float oa, ob;         ///< candidates: height > oa + ob z^2 ...
  float max_h;          ///< ... and height < max_h
};
struct LabelCounts {
  std::size_t valid = 0, inliers = 0;
};
constexpr std::size_t kLabelBlock = 1024;

/// Per pixel of xyz[0, 3 n): label (invalid / plane / background), height above the plane
/// and 1 / z (NaN when invalid) and whether it is a cluster candidate. Branch-free, so it
/// vectorises: a pixel is valid when finite with z > 0 (valid_point), and a NaN height
/// fails every comparison. It needs both the bands copied to locals and the pointers
/// restrict: without either, g++ 12 leaves the loop scalar in both clones ("no vectype
/// for stmt" from `-fopt-info-vec-missed`; without the locals `b` is re-read after every
/// store, without restrict five outputs are too many to version for aliasing).
SQPOSE_KERNEL_CLONES
LabelCounts label_pixels(const float* __restrict xyz, std::size_t n, const LabelBands& b, float* __restrict height,
                         float* __restrict inv_z, std::int32_t* __restrict label, std::uint8_t* __restrict candidate) {
  constexpr float kMax = std::numeric_limits<float>::max();
  const float nx = b.nx, ny = b.ny, nz = b.nz, d = b.d, pa = b.pa, pb = b.pb, oa = b.oa, ob = b.ob, max_h = b.max_h;
  std::size_t valid = 0, inliers = 0;
  for (std::size_t i = 0; i < n; ++i) {
    const float x = xyz[3 * i], y = xyz[3 * i + 1], z = xyz[3 * i + 2];
    const bool ok = (std::abs(x) <= kMax) & (std::abs(y) <= kMax) & (z > 0.0f) & (z <= kMax);
    const float hgt = ((nx * x + ny * y) + nz * z) + d;  // Eigen's order for n.dot(q)
    const float z2 = z * z;
    const bool in = ok & (std::abs(hgt) < pa + pb * z2);
    height[i] = ok ? hgt : kNaN;
    inv_z[i] = ok ? 1.0f / z : kNaN;
    label[i] = ok ? (in ? kLabelPlane : kLabelBackground) : kLabelInvalid;
    candidate[i] = static_cast<std::uint8_t>(ok & (hgt > oa + ob * z2) & (hgt < max_h));
    valid += ok;
    inliers += in;
  }
  return {valid, inliers};
}

/// The least-squares plane of the flagged samples: n (towards the camera), d.
bool refine_plane(const SceneWorkspace& ws, std::size_t count, Vec3d& n, double& d) {
  Vec3d mean = Vec3d::Zero();
  std::size_t m = 0;
  for (std::size_t i = 0; i < count; ++i)
    if (ws.sample_inlier[i]) {
      mean += ws.samples[i].cast<double>();
      ++m;
    }
  if (m < 3) return false;
  mean /= static_cast<double>(m);
  Mat3d cov = Mat3d::Zero();
  for (std::size_t i = 0; i < count; ++i)
    if (ws.sample_inlier[i]) {
      const Vec3d q = ws.samples[i].cast<double>() - mean;
      cov += q * q.transpose();
    }
  Eigen::SelfAdjointEigenSolver<Mat3d> es(cov);
  if (es.info() != Eigen::Success) return false;
  Vec3d nn = es.eigenvectors().col(0);  // smallest eigenvalue
  if (!nn.allFinite() || nn.norm() < 0.5) return false;
  nn.normalize();
  double dd = -nn.dot(mean);
  if (dd < 0) {
    nn = -nn;
    dd = -dd;
  }
  n = nn;
  d = dd;
  return true;
}

/// Counts (and flags) the samples within their band of the plane.
std::size_t score(SceneWorkspace& ws, std::size_t count, const Vec3f& n, float d, bool flag) {
  std::size_t c = 0;
  for (std::size_t i = 0; i < count; ++i) {
    const float r = std::abs(n.dot(ws.samples[i]) + d);
    const bool in = r < ws.sample_band[i];
    c += in;
    if (flag) ws.sample_inlier[i] = in;
  }
  return c;
}

/// Andrew's monotone chain over ws.hull_in[0, m) into ws.hull (counter-clockwise).
void convex_hull(SceneWorkspace& ws, std::size_t m) {
  ws.hull_size = 0;
  if (m < 3) return;
  auto* p = ws.hull_in;
  std::sort(p, p + m, [](const Eigen::Vector2f& a, const Eigen::Vector2f& b) {
    return a.x() < b.x() || (a.x() == b.x() && a.y() < b.y());
  });
  std::size_t k = 0;
  for (std::size_t i = 0; i < m; ++i) {
    while (k >= 2 && cross2(ws.hull[k - 2], ws.hull[k - 1], p[i]) <= 0) --k;
    ws.hull[k++] = p[i];
  }
  for (std::size_t i = m - 1, t = k + 1; i-- > 0;) {
    while (k >= t && cross2(ws.hull[k - 2], ws.hull[k - 1], p[i]) <= 0) --k;
    ws.hull[k++] = p[i];
  }
  ws.hull_size = k > 1 ? k - 1 : k;
}

/// The orientation condition: a normal within max_tilt_deg of up_hint.
struct Tilt {
  Vec3d up;        ///< up_hint, unit
  double cos_max;  ///< cos(max_tilt_deg)
};

/// A RANSAC hypothesis n.q + d = 0 (n unit, d >= 0) and the samples within its band.
struct Hypothesis {
  Vec3f n = Vec3f::Zero();
  float d = 0;
  std::size_t inliers = 0;
};

/// The plane n.q + d = 0 as it is refined.
struct PlaneEstimate {
  Vec3d n;
  double d;
};

/// The lattice of samples (ws.samples, their inlier bands ws.sample_band): the valid pixels
/// of the smallest stride giving at most kMaxPlaneSamples cells. Returns how many.
std::size_t sample_lattice(const OrganisedCloud& cloud, const SceneOptions& o, SceneWorkspace& ws) {
  const int w = cloud.width, h = cloud.height;
  const Vec3f* p = cloud.points.data();
  int stride = 1;
  while ((static_cast<std::size_t>((w + stride - 1) / stride) *
          static_cast<std::size_t>((h + stride - 1) / stride)) > capacity::kMaxPlaneSamples)
    ++stride;
  std::size_t m = 0;
  for (int v = stride / 2; v < h; v += stride)
    for (int u = stride / 2; u < w; u += stride) {
      const std::size_t i = static_cast<std::size_t>(v) * static_cast<std::size_t>(w) + static_cast<std::size_t>(u);
      if (!valid_point(p[i])) continue;
      ws.samples[m] = p[i];
      ws.sample_band[m] = band(o.plane_band_a, o.plane_band_b, p[i].z());
      ++m;
    }
  return m;
}

/// RANSAC (deterministic, adaptive stop) over the m samples: the plane through three of
/// them, facing the camera and within the tilt, that holds the most samples.
Hypothesis ransac(SceneWorkspace& ws, std::size_t m, const Tilt& tilt, const SceneOptions& o) {
  SplitMix rng(o.seed);
  Hypothesis best;
  int needed = o.ransac_iterations;
  for (int it = 0; it < needed && it < o.ransac_iterations; ++it) {
    const Vec3f& a = ws.samples[rng.below(m)];
    const Vec3f& b = ws.samples[rng.below(m)];
    const Vec3f& c = ws.samples[rng.below(m)];
    Vec3f nn = (b - a).cross(c - a);
    const float len = nn.norm();
    // Degenerate triples: coincident or collinear (relative to their spread).
    if (!(len > 1e-3f * (b - a).squaredNorm() + 1e-12f)) continue;
    nn /= len;
    float d = -nn.dot(a);
    if (d < 0) {
      nn = -nn;
      d = -d;
    }
    if (nn.cast<double>().dot(tilt.up) < tilt.cos_max) continue;  // not horizontal-ish
    const std::size_t s = score(ws, m, nn, d, false);
    if (s > best.inliers) {
      best = {nn, d, s};
      // Adaptive stop: enough draws that an all-inlier triple was drawn with the
      // requested confidence (Fischler & Bolles).
      const double wr = static_cast<double>(s) / static_cast<double>(m);
      const double denom = std::log(std::max(1e-12, 1.0 - wr * wr * wr));
      const double k = std::log(1.0 - o.ransac_confidence) / denom;
      needed = static_cast<int>(std::min<double>(o.ransac_iterations, std::ceil(k)));
    }
  }
  return best;
}

/// Least-squares refinement on the inlier samples, twice (the band moves with the plane),
/// each kept while it stays within the tilt and holds no fewer samples. ws.sample_inlier
/// flags the inliers of the plane returned.
PlaneEstimate refine_on_samples(SceneWorkspace& ws, std::size_t m, const Hypothesis& best, const Tilt& tilt) {
  PlaneEstimate e{best.n.cast<double>(), best.d};
  std::size_t inliers = best.inliers;
  score(ws, m, best.n, best.d, true);
  for (int r = 0; r < 2; ++r) {
    Vec3d n2;
    double d2;
    if (!refine_plane(ws, m, n2, d2) || n2.dot(tilt.up) < tilt.cos_max) break;
    const std::size_t s = score(ws, m, n2.cast<float>(), static_cast<float>(d2), false);
    if (s < inliers) break;
    e = {n2, d2};
    inliers = s;
    score(ws, m, e.n.cast<float>(), static_cast<float>(e.d), true);
  }
  return e;
}

/// Sums over a frame's plane inliers of q and q q^T, q = p - ref.
struct InlierMoments {
  Vec3d s1 = Vec3d::Zero();
  Mat3d s2 = Mat3d::Zero();
  std::size_t count = 0;
};

/// The moments of the inliers of plane (nf, df) among every other row and column of the
/// frame (a quarter of the pixels is plenty for three numbers).
InlierMoments inlier_moments(const OrganisedCloud& cloud, const SceneOptions& o, const Vec3f& nf, float df,
                             const Vec3f& ref) {
  const int w = cloud.width, h = cloud.height;
  const Vec3f* p = cloud.points.data();
  InlierMoments m;
  for (int v = 0; v < h; v += 2) {
    float mo[9] = {};  // per row in float (centred on `ref`, so a row's sums stay exact enough)
    std::size_t row = 0;
    for (int u = 0; u < w; u += 2) {
      const std::size_t i = static_cast<std::size_t>(v) * static_cast<std::size_t>(w) + static_cast<std::size_t>(u);
      // NaN points fail the comparison; points behind the camera are not pixels. Branch-
      // free: an outlier adds zeros (x + 0 = x, so the sums are those of the inliers).
      const bool in = (p[i].z() > 0.0f) &
                      (std::abs(nf.dot(p[i]) + df) < band(o.plane_band_a, o.plane_band_b, p[i].z()));
      const Vec3f q = in ? Vec3f(p[i] - ref) : Vec3f::Zero();
      mo[0] += q.x(); mo[1] += q.y(); mo[2] += q.z();
      mo[3] += q.x() * q.x(); mo[4] += q.x() * q.y(); mo[5] += q.x() * q.z();
      mo[6] += q.y() * q.y(); mo[7] += q.y() * q.z(); mo[8] += q.z() * q.z();
      row += in;
    }
    m.s1 += Vec3d(mo[0], mo[1], mo[2]);
    Mat3d r;
    r << mo[3], mo[4], mo[5], mo[4], mo[6], mo[7], mo[5], mo[7], mo[8];
    m.s2 += r;
    m.count += row;
  }
  return m;
}

/// A last least-squares fit on the inliers among all pixels (the lattice alone leaves
/// about half a degree of tilt on a noisy, quantised frame), relative to a point near the
/// plane so the float moments keep their precision. Kept when within the tilt.
void refine_on_pixels(const OrganisedCloud& cloud, const SceneOptions& o, const Tilt& tilt, PlaneEstimate& e) {
  const Vec3f ref = (-e.d * e.n).cast<float>();
  const InlierMoments m = inlier_moments(cloud, o, e.n.cast<float>(), static_cast<float>(e.d), ref);
  if (m.count < 3) return;
  const Vec3d mean = m.s1 / static_cast<double>(m.count);
  const Mat3d cov = m.s2 / static_cast<double>(m.count) - mean * mean.transpose();
  Eigen::SelfAdjointEigenSolver<Mat3d> es(cov);
  Vec3d n2 = es.eigenvectors().col(0);
  if (!(es.info() == Eigen::Success && n2.allFinite() && n2.norm() > 0.5)) return;
  n2.normalize();
  if (n2.dot(e.n) < 0) n2 = -n2;
  if (n2.dot(tilt.up) >= tilt.cos_max) {
    e.n = n2;
    e.d = -e.n.dot(mean + ref.cast<double>());
  }
}

/// The plane's extent: its coordinates (ws.plane_origin, plane_e1, plane_e2) and the
/// convex hull of the inlier samples in them (ws.hull; from the lattice alone, so a plane
/// that is no table is refused before the frame's pass). Returns the inlier samples.
std::size_t inlier_hull(SceneWorkspace& ws, std::size_t m, const PlaneEstimate& e) {
  ws.plane_origin = -e.d * e.n;
  ws.plane_e1 = (std::abs(e.n.x()) < 0.9 ? Vec3d::UnitX() : Vec3d::UnitY()).cross(e.n).normalized();
  ws.plane_e2 = e.n.cross(ws.plane_e1);
  std::size_t hm = 0;
  for (std::size_t i = 0; i < m; ++i) {
    if (!ws.sample_inlier[i]) continue;
    const Vec3d q = ws.samples[i].cast<double>() - ws.plane_origin;
    ws.hull_in[hm++] = Eigen::Vector2f(static_cast<float>(q.dot(ws.plane_e1)),
                                       static_cast<float>(q.dot(ws.plane_e2)));
  }
  convex_hull(ws, hm);
  return hm;
}

/// Opaque: the lattice samples clearly below the plane whose rays (from the camera, at the
/// origin, above the plane) cross it inside the hull were seen through it. Returns how many.
std::size_t seen_through(const SceneWorkspace& ws, std::size_t m, const PlaneEstimate& e) {
  std::size_t through = 0;
  for (std::size_t i = 0; i < m; ++i) {
    const Vec3d q = ws.samples[i].cast<double>();
    const double s = e.n.dot(q) + e.d;
    if (!(s < -2.0 * ws.sample_band[i])) continue;
    const Vec3d x = (-e.d / e.n.dot(q)) * q - ws.plane_origin;  // n.q < -d < 0
    through += inside_hull(ws, Eigen::Vector2f(static_cast<float>(x.dot(ws.plane_e1)),
                                               static_cast<float>(x.dot(ws.plane_e2))));
  }
  return through;
}

/// Appends to above[count...] the indices i0 + j of the flagged candidate[0, len) and
/// returns the new count. Branch-free, eight flags at a time, skipping the eights without
/// one (most of a frame is table and background).
std::size_t append_candidates(std::uint8_t (&candidate)[kLabelBlock], std::size_t len, std::size_t i0,
                              std::uint32_t* above, std::size_t count) {
  static_assert(kLabelBlock % 8 == 0);
  const std::size_t padded = (len + 7) & ~std::size_t{7};
  for (std::size_t j = len; j < padded; ++j) candidate[j] = 0;
  for (std::size_t j0 = 0; j0 < padded; j0 += 8) {
    std::uint64_t eight;
    std::memcpy(&eight, candidate + j0, 8);
    if (eight == 0) continue;
    for (std::size_t j = j0, j1 = std::min(j0 + 8, len); j < j1; ++j) {
      above[count] = static_cast<std::uint32_t>(i0 + j);  // count <= i0 + j < n
      count += candidate[j];
    }
  }
  return count;
}

struct FrameCounts {
  std::size_t valid = 0, inliers = 0, candidates = 0;
};

/// Every pixel, in one pass: valid or not, height above the plane and 1 / z, plane inlier
/// (ws.height, ws.inv_z, ws.label), and the list of the pixels in the object band above it
/// (ws.above: segment_objects' candidates). The candidates start at the object band, or at
/// the lower grow band (hysteresis), which starts below the (wider) plane band, so an
/// object keeps its lowest centimetre: plane inliers may be candidates too.
FrameCounts label_frame(const OrganisedCloud& cloud, const SceneOptions& o, const PlaneEstimate& e,
                        SceneWorkspace& ws) {
  const std::size_t n = cloud.points.size();
  const Vec3f* p = cloud.points.data();
  const Vec3f nf = e.n.cast<float>();
  const float df = static_cast<float>(e.d);
  const float pa = static_cast<float>(o.plane_band_a), pb = static_cast<float>(o.plane_band_b);
  const bool grow = o.grow_steps > 0;
  const float oa = static_cast<float>(grow ? std::min(o.object_height_a, o.grow_height_a) : o.object_height_a);
  const float ob = static_cast<float>(grow ? std::min(o.object_height_b, o.grow_height_b) : o.object_height_b);
  const float max_h = static_cast<float>(o.max_height);
  const LabelBands bands{nf.x(), nf.y(), nf.z(), df, pa, pb, oa, ob, max_h};
  FrameCounts counts;
  for (std::size_t i0 = 0; i0 < n; i0 += kLabelBlock) {
    const std::size_t len = std::min(kLabelBlock, n - i0);
    std::uint8_t candidate[kLabelBlock];
    const LabelCounts c = label_pixels(p[i0].data(), len, bands, ws.height + i0, ws.inv_z + i0, ws.label + i0, candidate);
    counts.valid += c.valid;
    counts.inliers += c.inliers;
    counts.candidates = append_candidates(candidate, len, i0, ws.above, counts.candidates);
  }
  return counts;
}

}  // namespace

Result<ScenePlane> find_table_plane(const OrganisedCloud& cloud, const SceneOptions& o, SceneWorkspace& ws) {
  SQPOSE_TRY(validate_view(cloud));
  SQPOSE_TRY(validate(o));
  const std::size_t n = cloud.points.size();
  const Vec3f* p = cloud.points.data();
  ws.hull_size = 0;
  ws.above_count = 0;
  ws.valid_points = 0;

  const std::size_t m = sample_lattice(cloud, o, ws);
  if (m < 3) {
    label_without_plane(p, n, ws);
    return unexpected(Errc::not_found, ws.valid_points == 0 ? "no valid pixel" : "too few valid pixels for a plane");
  }
  const Tilt tilt{o.up_hint.normalized(), std::cos(o.max_tilt_deg * std::numbers::pi / 180.0)};
  const Hypothesis best = ransac(ws, m, tilt, o);
  if (best.inliers < 3) {
    label_without_plane(p, n, ws);
    return unexpected(Errc::not_found, "no plane within max_tilt_deg of up_hint");
  }
  PlaneEstimate e = refine_on_samples(ws, m, best, tilt);
  refine_on_pixels(cloud, o, tilt, e);

  const std::size_t hull_inliers = inlier_hull(ws, m, e);
  if (o.max_see_through < 1.0 &&
      static_cast<double>(seen_through(ws, m, e)) > o.max_see_through * static_cast<double>(hull_inliers)) {
    ws.hull_size = 0;
    label_without_plane(p, n, ws);
    return unexpected(Errc::not_found, "the best plane is seen through (it cuts a steeper surface): no support");
  }

  const FrameCounts counts = label_frame(cloud, o, e, ws);
  ws.valid_points = counts.valid;
  const double need = std::max<double>(static_cast<double>(o.min_plane_inliers),
                                       o.min_plane_fraction * static_cast<double>(counts.valid));
  if (static_cast<double>(counts.inliers) < need) {
    ws.hull_size = 0;
    for (std::size_t i = 0; i < n; ++i)
      if (ws.label[i] == kLabelPlane) ws.label[i] = kLabelBackground;
    return unexpected(Errc::not_found, "the best plane holds too few pixels");
  }
  ws.above_count = counts.candidates;

  ScenePlane plane;
  plane.n = e.n;
  plane.d = e.d;
  plane.inliers = counts.inliers;
  return plane;
}

}  // namespace sqpose::scene
