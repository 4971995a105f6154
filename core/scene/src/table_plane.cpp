// SPDX-License-Identifier: BSD-3-Clause
// The table plane (scene.hpp: find_support_plane): RANSAC on a lattice of the frame's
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

/// The plane and bands of the labelling pass (find_support_plane's last step).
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
/// store, without restrict five outputs are too many to version for aliasing), 56
/// instructions a pixel in callgrind.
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

}  // namespace

Result<ScenePlane> find_support_plane(const OrganisedCloud& cloud, const SceneOptions& o,
                                      SceneWorkspace& ws) {
  SQPOSE_TRY(validate_view(cloud));
  SQPOSE_TRY(validate(o));
  const int w = cloud.width, h = cloud.height;
  const std::size_t n = cloud.points.size();
  const Vec3f* p = cloud.points.data();

  ws.hull_size = 0;
  ws.above_count = 0;
  ws.valid_points = 0;

  // The lattice of samples: the smallest stride giving at most kMaxPlaneSamples cells.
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
  if (m < 3) {
    label_without_plane(p, n, ws);
    return unexpected(Errc::not_found, ws.valid_points == 0 ? "no valid pixel" : "too few valid pixels for a plane");
  }

  const Vec3d up = o.up_hint.normalized();
  const double cos_tilt = std::cos(o.max_tilt_deg * std::numbers::pi / 180.0);
  SplitMix rng(o.seed);
  std::size_t best = 0;
  Vec3f best_n = Vec3f::Zero();
  float best_d = 0;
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
    if (nn.cast<double>().dot(up) < cos_tilt) continue;  // not horizontal-ish
    const std::size_t s = score(ws, m, nn, d, false);
    if (s > best) {
      best = s;
      best_n = nn;
      best_d = d;
      // Adaptive stop: enough draws that an all-inlier triple was drawn with the
      // requested confidence (Fischler & Bolles).
      const double wr = static_cast<double>(s) / static_cast<double>(m);
      const double denom = std::log(std::max(1e-12, 1.0 - wr * wr * wr));
      const double k = std::log(1.0 - o.ransac_confidence) / denom;
      needed = static_cast<int>(std::min<double>(o.ransac_iterations, std::ceil(k)));
    }
  }
  if (best < 3) {
    label_without_plane(p, n, ws);
    return unexpected(Errc::not_found, "no plane within max_tilt_deg of up_hint");
  }

  // Least-squares refinement on the inliers (twice: the band moves with the plane).
  Vec3d nd = best_n.cast<double>();
  double dd = best_d;
  score(ws, m, best_n, best_d, true);
  for (int r = 0; r < 2; ++r) {
    Vec3d n2;
    double d2;
    if (!refine_plane(ws, m, n2, d2) || n2.dot(up) < cos_tilt) break;
    const std::size_t s = score(ws, m, n2.cast<float>(), static_cast<float>(d2), false);
    if (s < best) break;
    nd = n2;
    dd = d2;
    best = s;
    score(ws, m, nd.cast<float>(), static_cast<float>(dd), true);
  }

  // A last least-squares fit on the inliers among all pixels (the lattice alone leaves
  // about half a degree of tilt on a noisy, quantised frame), relative to a point near
  // the plane so the float moments keep their precision.
  {
    const Vec3f nf0 = nd.cast<float>();
    const float df0 = static_cast<float>(dd);
    const Vec3f ref = (-dd * nd).cast<float>();
    Vec3d s1 = Vec3d::Zero();
    Mat3d s2 = Mat3d::Zero();
    std::size_t cnt = 0;
    // Every other row and column: a quarter of the pixels is plenty for three numbers.
    for (int v = 0; v < h; v += 2) {
      float mo[9] = {};  // per row in float (centred on `ref`, so a row's sums stay exact enough)
      std::size_t row = 0;
      for (int u = 0; u < w; u += 2) {
        const std::size_t i = static_cast<std::size_t>(v) * static_cast<std::size_t>(w) + static_cast<std::size_t>(u);
        // NaN points fail the comparison; points behind the camera are not pixels. Branch-
        // free: an outlier adds zeros (x + 0 = x, so the sums are those of the inliers).
        const bool in = (p[i].z() > 0.0f) &
                        (std::abs(nf0.dot(p[i]) + df0) < band(o.plane_band_a, o.plane_band_b, p[i].z()));
        const Vec3f q = in ? Vec3f(p[i] - ref) : Vec3f::Zero();
        mo[0] += q.x(); mo[1] += q.y(); mo[2] += q.z();
        mo[3] += q.x() * q.x(); mo[4] += q.x() * q.y(); mo[5] += q.x() * q.z();
        mo[6] += q.y() * q.y(); mo[7] += q.y() * q.z(); mo[8] += q.z() * q.z();
        row += in;
      }
      s1 += Vec3d(mo[0], mo[1], mo[2]);
      Mat3d r;
      r << mo[3], mo[4], mo[5], mo[4], mo[6], mo[7], mo[5], mo[7], mo[8];
      s2 += r;
      cnt += row;
    }
    if (cnt >= 3) {
      const Vec3d mean = s1 / static_cast<double>(cnt);
      const Mat3d cov = s2 / static_cast<double>(cnt) - mean * mean.transpose();
      Eigen::SelfAdjointEigenSolver<Mat3d> es(cov);
      Vec3d n2 = es.eigenvectors().col(0);
      if (es.info() == Eigen::Success && n2.allFinite() && n2.norm() > 0.5) {
        n2.normalize();
        if (n2.dot(nd) < 0) n2 = -n2;
        if (n2.dot(up) >= cos_tilt) {
          nd = n2;
          dd = -nd.dot(mean + ref.cast<double>());
        }
      }
    }
  }

  // The plane's extent: the convex hull of the inlier samples in plane coordinates (from
  // the lattice alone, so a plane that is no support is refused before the frame's pass).
  ws.plane_origin = -dd * nd;
  ws.plane_e1 = (std::abs(nd.x()) < 0.9 ? Vec3d::UnitX() : Vec3d::UnitY()).cross(nd).normalized();
  ws.plane_e2 = nd.cross(ws.plane_e1);
  std::size_t hm = 0;
  for (std::size_t i = 0; i < m; ++i) {
    if (!ws.sample_inlier[i]) continue;
    const Vec3d q = ws.samples[i].cast<double>() - ws.plane_origin;
    ws.hull_in[hm++] = Eigen::Vector2f(static_cast<float>(q.dot(ws.plane_e1)),
                                       static_cast<float>(q.dot(ws.plane_e2)));
  }
  convex_hull(ws, hm);
  // Opaque: the lattice samples clearly below the plane whose rays (from the camera, at
  // the origin, above the plane) cross it inside the hull were seen through it.
  if (o.max_see_through < 1.0) {
    std::size_t through = 0;
    for (std::size_t i = 0; i < m; ++i) {
      const Vec3d q = ws.samples[i].cast<double>();
      const double s = nd.dot(q) + dd;
      if (!(s < -2.0 * ws.sample_band[i])) continue;
      const Vec3d x = (-dd / nd.dot(q)) * q - ws.plane_origin;  // nd.q < -dd < 0
      through += inside_hull(ws, Eigen::Vector2f(static_cast<float>(x.dot(ws.plane_e1)),
                                                 static_cast<float>(x.dot(ws.plane_e2))));
    }
    if (static_cast<double>(through) > o.max_see_through * static_cast<double>(hm)) {
      ws.hull_size = 0;
      label_without_plane(p, n, ws);
      return unexpected(Errc::not_found, "the best plane is seen through (it cuts a steeper surface): no support");
    }
  }

  // Every pixel, in one pass: valid or not, height above the plane and 1 / z, plane inlier, and
  // the list of the pixels in the object band above it (segment_objects' candidates).
  const Vec3f nf = nd.cast<float>();
  const float df = static_cast<float>(dd);
  const float pa = static_cast<float>(o.plane_band_a), pb = static_cast<float>(o.plane_band_b);
  // The candidates start at the object band, or at the lower grow band (hysteresis).
  const bool grow = o.grow_steps > 0;
  const float oa = static_cast<float>(grow ? std::min(o.object_height_a, o.grow_height_a) : o.object_height_a);
  const float ob = static_cast<float>(grow ? std::min(o.object_height_b, o.grow_height_b) : o.object_height_b);
  const float max_h = static_cast<float>(o.max_height);
  const LabelBands bands{nf.x(), nf.y(), nf.z(), df, pa, pb, oa, ob, max_h};
  std::size_t inliers = 0, valid = 0, above = 0;
  for (std::size_t i0 = 0; i0 < n; i0 += kLabelBlock) {
    const std::size_t len = std::min(kLabelBlock, n - i0);
    std::uint8_t candidate[kLabelBlock];
    const LabelCounts c = label_pixels(p[i0].data(), len, bands, ws.height + i0, ws.inv_z + i0, ws.label + i0, candidate);
    valid += c.valid;
    inliers += c.inliers;
    // The block's candidates appended, branch-free, eight flags at a time, skipping the
    // eights without one (most of a frame is table and background). The candidate band
    // starts below the (wider) plane band, so an object keeps its lowest centimetre: plane
    // inliers may be candidates too.
    static_assert(kLabelBlock % 8 == 0);
    const std::size_t padded = (len + 7) & ~std::size_t{7};
    for (std::size_t j = len; j < padded; ++j) candidate[j] = 0;
    for (std::size_t j0 = 0; j0 < padded; j0 += 8) {
      std::uint64_t eight;
      std::memcpy(&eight, candidate + j0, 8);
      if (eight == 0) continue;
      for (std::size_t j = j0, j1 = std::min(j0 + 8, len); j < j1; ++j) {
        ws.above[above] = static_cast<std::uint32_t>(i0 + j);  // above <= i0 + j < n
        above += candidate[j];
      }
    }
  }
  ws.valid_points = valid;
  const double need = std::max<double>(static_cast<double>(o.min_plane_inliers),
                                       o.min_plane_fraction * static_cast<double>(valid));
  if (static_cast<double>(inliers) < need) {
    ws.hull_size = 0;
    for (std::size_t i = 0; i < n; ++i)
      if (ws.label[i] == kLabelPlane) ws.label[i] = kLabelBackground;
    return unexpected(Errc::not_found, "the best plane holds too few pixels");
  }
  ws.above_count = above;

  ScenePlane plane;
  plane.n = nd;
  plane.d = dd;
  plane.inliers = inliers;
  return plane;
}

}  // namespace sqpose::scene
