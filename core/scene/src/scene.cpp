// SPDX-License-Identifier: BSD-3-Clause
// The scene pipeline (scene.hpp): depth -> points, support plane by RANSAC, clusters by
// flood fill on the organised grid, a multi-scale superquadric fit per cluster. Every
// buffer is in the SceneWorkspace; nothing here allocates.
#include "sqpose/core/scene/scene.hpp"

#include "sqpose/core/detail/kernel_clones.hpp"
#include "sqpose/core/fit/support_plane.hpp"
#include "sqpose/core/math/even_subsample.hpp"
#include "sqpose/core/math/row_divider.hpp"

#include <Eigen/Eigenvalues>
#include <Eigen/Geometry>
#include <algorithm>
#include <cmath>
#include <cstring>
#include <limits>
#include <numbers>

namespace sqpose::scene {
namespace {

constexpr float kNaN = std::numeric_limits<float>::quiet_NaN();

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

Status validate_view(const OrganisedCloud& c) {
  if (c.width <= 0 || c.height <= 0) return Status(Errc::invalid_argument, "empty frame");
  const std::size_t n = static_cast<std::size_t>(c.width) * static_cast<std::size_t>(c.height);
  if (n > capacity::kMaxFramePixels)
    return Status(Errc::capacity_exceeded, "frame larger than kMaxFramePixels");
  if (c.points.size() != n) return Status(Errc::invalid_argument, "point count is not width * height");
  return {};
}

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

double cross2(const Eigen::Vector2f& o, const Eigen::Vector2f& a, const Eigen::Vector2f& b) {
  return double(a.x() - o.x()) * double(b.y() - o.y()) - double(a.y() - o.y()) * double(b.x() - o.x());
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

bool inside_hull(const SceneWorkspace& ws, const Eigen::Vector2f& q) {
  if (ws.hull_size < 3) return false;
  for (std::size_t i = 0; i < ws.hull_size; ++i) {
    const Eigen::Vector2f& a = ws.hull[i];
    const Eigen::Vector2f& b = ws.hull[(i + 1) % ws.hull_size];
    if (cross2(a, b, q) < 0) return false;
  }
  return true;
}

/// One row of depth samples to points (xyz[0, 3 w)), branch-free so that it vectorises:
/// a reading outside [zlo, zhi] (or NaN) becomes a NaN point (NaN times anything is NaN).
template <typename Sample, typename ToZ>
SQPOSE_KERNEL_CLONES void convert_row(const Sample* s, int w, float cx, float ifx, float yv, float zlo,
                                      float zhi, float* xyz, ToZ to_z) {
  for (int u = 0; u < w; ++u) {
    const float z0 = to_z(s[u]);
    const float z = (z0 >= zlo) & (z0 <= zhi) ? z0 : kNaN;
    xyz[3 * u] = z * (static_cast<float>(u) - cx) * ifx;
    xyz[3 * u + 1] = z * yv;
    xyz[3 * u + 2] = z;
  }
}

/// Fills ws.points from any sample type; `to_z` maps a sample to metres (<= 0 or NaN:
/// no reading).
template <typename Sample, typename ToZ>
Result<OrganisedCloud> convert(std::span<const Sample> s, int w, int h, const Intrinsics& k,
                               const SceneOptions& o, SceneWorkspace& ws, ToZ to_z) {
  if (w <= 0 || h <= 0) return unexpected(Errc::invalid_argument, "empty depth image");
  const std::size_t n = static_cast<std::size_t>(w) * static_cast<std::size_t>(h);
  if (n > capacity::kMaxFramePixels)
    return unexpected(Errc::capacity_exceeded, "depth image larger than kMaxFramePixels");
  if (s.size() != n) return unexpected(Errc::invalid_argument, "sample count is not width * height");
  if (Status st = validate(k, w, h); !st) return unexpected(st.error());
  const float ifx = static_cast<float>(1.0 / k.fx), ify = static_cast<float>(1.0 / k.fy);
  const float cx = static_cast<float>(k.cx), cy = static_cast<float>(k.cy);
  const float zlo = static_cast<float>(o.min_depth), zhi = static_cast<float>(o.max_depth);
  for (int v = 0; v < h; ++v) {
    const float yv = (static_cast<float>(v) - cy) * ify;
    const std::size_t row = static_cast<std::size_t>(v) * static_cast<std::size_t>(w);
    convert_row(s.data() + row, w, cx, ifx, yv, zlo, zhi, ws.points[row].data(), to_z);
  }
  return OrganisedCloud{PointSpan(ws.points, n), w, h};
}

}  // namespace

const char* to_string(SceneOutcome o) noexcept {
  switch (o) {
    case SceneOutcome::objects_found: return "objects found";
    case SceneOutcome::no_valid_points: return "no pixel has a valid depth";
    case SceneOutcome::no_plane: return "no support plane";
    case SceneOutcome::nothing_on_plane: return "nothing graspable on the support plane";
  }
  return "unknown";
}

Status validate(const Intrinsics& k, int width, int height) {
  auto ok_f = [](double f) { return std::isfinite(f) && f >= 10.0 && f <= 1e5; };
  if (!ok_f(k.fx) || !ok_f(k.fy))
    return Status(Errc::invalid_argument, "absurd intrinsics: fx, fy must be in [10, 100000] px");
  if (!std::isfinite(k.cx) || !std::isfinite(k.cy) || k.cx < -width || k.cx > 2.0 * width ||
      k.cy < -height || k.cy > 2.0 * height)
    return Status(Errc::invalid_argument, "absurd intrinsics: principal point far outside the image");
  return {};
}

Status validate(const SceneOptions& o) {
  auto pos = [](double v) { return std::isfinite(v) && v > 0.0; };
  auto nonneg = [](double v) { return std::isfinite(v) && v >= 0.0; };
  if (!nonneg(o.min_depth) || !pos(o.max_depth) || o.max_depth <= o.min_depth)
    return Status(Errc::invalid_argument, "depth range: 0 <= min_depth < max_depth");
  if (!o.up_hint.allFinite() || o.up_hint.norm() < 1e-6)
    return Status(Errc::invalid_argument, "up_hint must be a finite non-zero vector");
  if (!(o.max_tilt_deg > 0.0 && o.max_tilt_deg <= 90.0))
    return Status(Errc::invalid_argument, "max_tilt_deg must be in (0, 90]");
  if (!pos(o.plane_band_a) || !nonneg(o.plane_band_b) || !pos(o.object_height_a) ||
      !nonneg(o.object_height_b) || !pos(o.jump_a) || !nonneg(o.jump_b) || !pos(o.max_height) ||
      !nonneg(o.crease_a) || !nonneg(o.crease_b) || !nonneg(o.grow_height_a) || !nonneg(o.grow_height_b))
    return Status(Errc::invalid_argument, "distance bands must be finite, a > 0, b >= 0");
  if (o.absorb_specks < 0 || o.absorb_specks > 64)
    return Status(Errc::invalid_argument, "absorb_specks must be in 0..64");
  if (o.grow_steps < 0 || o.grow_steps > 64)
    return Status(Errc::invalid_argument, "grow_steps must be in 0..64");
  if (o.ransac_iterations < 1 || o.ransac_iterations > 100000)
    return Status(Errc::invalid_argument, "ransac_iterations must be in 1..100000");
  if (!(o.ransac_confidence > 0.0 && o.ransac_confidence < 1.0))
    return Status(Errc::invalid_argument, "ransac_confidence must be in (0, 1)");
  if (!(o.max_see_through >= 0.0 && o.max_see_through <= 1.0))
    return Status(Errc::invalid_argument, "max_see_through must be in [0, 1]");
  if (!(o.min_plane_fraction >= 0.0 && o.min_plane_fraction <= 1.0))
    return Status(Errc::invalid_argument, "min_plane_fraction must be in [0, 1]");
  if (o.crease_step < 0 || o.crease_step > 64)
    return Status(Errc::invalid_argument, "crease_step must be in 0..64");
  if (o.min_cluster_points < 11 || o.max_cluster_points > capacity::kMaxClusterPoints ||
      o.min_cluster_points > o.max_cluster_points)
    return Status(Errc::invalid_argument,
                  "cluster sizes: 11 <= min_cluster_points <= max_cluster_points <= kMaxClusterPoints");
  if (!pos(o.max_object_extent)) return Status(Errc::invalid_argument, "max_object_extent must be > 0");
  if (!(o.part_fraction >= 0.0 && o.part_fraction <= 1.0) || !(nonneg(o.part_margin) && o.part_margin <= 1.0))
    return Status(Errc::invalid_argument, "part_fraction must be in [0, 1], part_margin in [0, 1]");
  return {};
}

Result<OrganisedCloud> depth_to_points(const DepthImage& image, const Intrinsics& k,
                                       const SceneOptions& options, SceneWorkspace& ws) {
  if (image.encoding == DepthEncoding::linear) {
    if (!(std::isfinite(image.metres_per_count) && image.metres_per_count > 0.0))
      return unexpected(Errc::invalid_argument, "metres_per_count must be > 0");
    const float scale = static_cast<float>(image.metres_per_count);
    return convert(image.samples, image.width, image.height, k, options, ws,
                   [scale](std::uint16_t s) { return static_cast<float>(s) * scale; });
  }
  return convert(image.samples, image.width, image.height, k, options, ws, [](std::uint16_t d) {
    // 2047 = no reading; d >= 1092 lies beyond infinity.
    if (d >= 1092) return 0.0f;
    return static_cast<float>(351.3 / (1092.5 - static_cast<double>(d)));
  });
}

Result<OrganisedCloud> depth_to_points(std::span<const float> depth_m, int width, int height,
                                       const Intrinsics& k, const SceneOptions& options,
                                       SceneWorkspace& ws) {
  return convert(depth_m, width, height, k, options, ws, [](float z) { return z; });
}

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

Status segment_objects(const OrganisedCloud& cloud, const ScenePlane& plane,
                       const SceneOptions& o, SceneWorkspace& ws, SceneResult& out) {
  SQPOSE_TRY(validate_view(cloud));
  SQPOSE_TRY(validate(o));
  (void)plane;  // ws.height and ws.above hold the distances to it (find_support_plane)
  const int w = cloud.width, h = cloud.height;
  const RowDivider rows(static_cast<std::uint32_t>(w));  // validate_view: w >= 1, w h <= kMaxFramePixels
  const std::size_t sw = static_cast<std::size_t>(w);
  const Vec3f* p = cloud.points.data();
  constexpr std::int32_t kCandidate = -5;  // above the plane, not yet in a component
  constexpr std::int32_t kWeak = -6;       // in the grow band, not yet in a component
  const std::uint32_t* cand = ws.above;    // the candidates, in scan order
  const std::size_t nc = ws.above_count;
  const float ja = static_cast<float>(o.jump_a), jb = static_cast<float>(o.jump_b);

  // 1. Candidates: the valid pixels in the object height band; below it, in the grow band,
  // the weak ones (listed by the plane search; every other pixel keeps its invalid /
  // plane / background label).
  {
    const float oa = static_cast<float>(o.object_height_a), ob = static_cast<float>(o.object_height_b);
    for (std::size_t c = 0; c < nc; ++c) {
      const std::size_t i = cand[c];
      const float z = p[i].z();
      ws.label[i] = ws.height[i] > oa + ob * z * z ? kCandidate : kWeak;
    }
  }
  auto jump_ok = [&](std::size_t i, std::size_t j) {
    const float zi = p[i].z(), zj = p[j].z();
    const float zm = std::min(zi, zj);
    return std::abs(zi - zj) < ja + jb * zm * zm;
  };

  auto absorb = [&](SceneWorkspace::Component& c, std::size_t i, int u, int v) {
    ++c.count;
    c.u0 = std::min(c.u0, u);
    c.u1 = std::max(c.u1, u);
    c.v0 = std::min(c.v0, v);
    c.v1 = std::max(c.v1, v);
    c.lo = c.lo.cwiseMin(p[i]);
    c.hi = c.hi.cwiseMax(p[i]);
    c.sum += p[i].cast<double>();
    c.min_height = std::min(c.min_height, ws.height[i]);
    c.max_height = std::max(c.max_height, ws.height[i]);
  };

  // 2. Concave creases: the point lies behind the chord of its neighbours k pixels away
  // (1/z is affine along a 3D line's image, so the chord's depth here is the harmonic
  // mean of the ends').
  const int k = o.crease_step;
  const float ca = static_cast<float>(o.crease_a), cb = static_cast<float>(o.crease_b);
  for (std::size_t c = 0; c < nc; ++c) {
    const std::size_t i = cand[c];
    bool crease = false;
    if (k > 0) {
      const int v = static_cast<int>(rows.row(static_cast<std::uint32_t>(i)));
      const int u = static_cast<int>(i - static_cast<std::size_t>(v) * sw);
      const float zi = p[i].z();
      const float thr = ca + cb * zi * zi;
      // Both ends on the same surface as i (no depth edge in between); NaN ends fail.
      const float jmp = (ja + jb * zi * zi) * static_cast<float>(k);
      auto behind = [&](std::size_t a, std::size_t b) {
        const float za = p[a].z(), zb = p[b].z();
        if (!(std::abs(za - zi) <= jmp && std::abs(zb - zi) <= jmp)) return false;
        const float zc = 2.0f / (ws.inv_z[a] + ws.inv_z[b]);  // 1 / z from find_support_plane
        return zi - zc > thr;
      };
      const std::size_t ku = static_cast<std::size_t>(k), kv = static_cast<std::size_t>(k) * sw;
      if (u >= k && u + k < w) crease = behind(i - ku, i + ku);
      if (!crease && v >= k && v + k < h) crease = behind(i - kv, i + kv);
    }
    ws.crease[i] = crease;
  }

  // 3. Flood fill the non-crease candidates into components.
  ws.component_count = 0;
  out.clusters = 0;
  std::size_t over_capacity = 0;
  for (std::size_t sc = 0; sc < nc; ++sc) {
    const std::size_t seed = cand[sc];
    if (ws.label[seed] != kCandidate || ws.crease[seed]) continue;
    const bool keep = ws.component_count < capacity::kMaxSceneComponents;
    const std::int32_t id = keep ? static_cast<std::int32_t>(ws.component_count) : kLabelRejected;
    SceneWorkspace::Component c{};
    c.u0 = w;
    c.v0 = h;
    c.u1 = c.v1 = -1;
    c.lo = Vec3f::Constant(std::numeric_limits<float>::infinity());
    c.hi = -c.lo;
    c.sum = Vec3d::Zero();
    c.min_height = std::numeric_limits<float>::infinity();
    c.max_height = -c.min_height;
    std::size_t head = 0, tail = 0;
    ws.queue[tail++] = static_cast<std::uint32_t>(seed);
    ws.label[seed] = id;
    while (head < tail) {
      const std::size_t i = ws.queue[head++];
      const int v = static_cast<int>(rows.row(static_cast<std::uint32_t>(i)));
      const int u = static_cast<int>(i - static_cast<std::size_t>(v) * sw);
      absorb(c, i, u, v);
      auto visit = [&](std::size_t j) {
        if (ws.label[j] == kCandidate && !ws.crease[j] && jump_ok(i, j)) {
          ws.label[j] = id;
          ws.queue[tail++] = static_cast<std::uint32_t>(j);
        }
      };
      if (u > 0) visit(i - 1);
      if (u + 1 < w) visit(i + 1);
      if (v > 0) visit(i - sw);
      if (v + 1 < h) visit(i + sw);
    }
    if (keep) {
      ws.components[ws.component_count++] = c;
    } else {
      ++over_capacity;
    }
    ++out.clusters;
  }

  // 4. Crease pixels join the component that reaches them first (multi-source BFS from
  // every component pixel next to one, in scan order), so creases cut connections but
  // lose no points.
  {
    std::size_t head = 0, tail = 0;
    auto open_crease = [&](std::size_t j) { return ws.label[j] == kCandidate && ws.crease[j]; };
    for (std::size_t c = 0; c < nc; ++c) {
      const std::size_t i = cand[c];
      if (!(ws.label[i] >= 0)) continue;
      const int v = static_cast<int>(rows.row(static_cast<std::uint32_t>(i)));
      const int u = static_cast<int>(i - static_cast<std::size_t>(v) * sw);
      const bool next_to_crease = (u > 0 && open_crease(i - 1)) || (u + 1 < w && open_crease(i + 1)) ||
                                  (v > 0 && open_crease(i - sw)) || (v + 1 < h && open_crease(i + sw));
      if (next_to_crease) ws.queue[tail++] = static_cast<std::uint32_t>(i);
    }
    while (head < tail) {
      const std::size_t i = ws.queue[head++];
      const int v = static_cast<int>(rows.row(static_cast<std::uint32_t>(i)));
      const int u = static_cast<int>(i - static_cast<std::size_t>(v) * sw);
      const std::int32_t id = ws.label[i];
      auto visit = [&](std::size_t j, int uj, int vj) {
        if (ws.label[j] == kCandidate && jump_ok(i, j)) {
          ws.label[j] = id;
          ws.queue[tail++] = static_cast<std::uint32_t>(j);
          absorb(ws.components[static_cast<std::size_t>(id)], j, uj, vj);
        }
      };
      if (u > 0) visit(i - 1, u - 1, v);
      if (u + 1 < w) visit(i + 1, u + 1, v);
      if (v > 0) visit(i - sw, u, v - 1);
      if (v + 1 < h) visit(i + sw, u, v + 1);
    }
  }
  // 4b. Hysteresis: weak pixels join the component that reaches them first, at most
  // grow_steps pixels out (a breadth-first search level by level).
  if (o.grow_steps > 0) {
    std::size_t head = 0, tail = 0;
    auto open_weak = [&](std::size_t j) { return ws.label[j] == kWeak; };
    for (std::size_t c = 0; c < nc; ++c) {
      const std::size_t i = cand[c];
      if (!(ws.label[i] >= 0)) continue;
      const int v = static_cast<int>(rows.row(static_cast<std::uint32_t>(i)));
      const int u = static_cast<int>(i - static_cast<std::size_t>(v) * sw);
      if ((u > 0 && open_weak(i - 1)) || (u + 1 < w && open_weak(i + 1)) || (v > 0 && open_weak(i - sw)) ||
          (v + 1 < h && open_weak(i + sw)))
        ws.queue[tail++] = static_cast<std::uint32_t>(i);
    }
    for (int step = 0; step < o.grow_steps && head < tail; ++step) {
      const std::size_t level_end = tail;
      while (head < level_end) {
        const std::size_t i = ws.queue[head++];
        const int v = static_cast<int>(rows.row(static_cast<std::uint32_t>(i)));
        const int u = static_cast<int>(i - static_cast<std::size_t>(v) * sw);
        const std::int32_t id = ws.label[i];
        auto visit = [&](std::size_t j, int uj, int vj) {
          if (ws.label[j] == kWeak && jump_ok(i, j)) {
            ws.label[j] = id;
            ws.queue[tail++] = static_cast<std::uint32_t>(j);
            absorb(ws.components[static_cast<std::size_t>(id)], j, uj, vj);
          }
        };
        if (u > 0) visit(i - 1, u - 1, v);
        if (u + 1 < w) visit(i + 1, u + 1, v);
        if (v > 0) visit(i - sw, u, v - 1);
        if (v + 1 < h) visit(i + sw, u, v + 1);
      }
    }
  }

  // 5. Which components are graspable objects.
  out.objects.clear();
  out.rejected_small = out.rejected_large = out.rejected_unsupported = 0;
  out.dropped_capacity = over_capacity;
  std::uint32_t order[capacity::kMaxSceneObjects];
  std::size_t kept = 0;
  for (std::size_t ci = 0; ci < ws.component_count; ++ci) {
    SceneWorkspace::Component& c = ws.components[ci];
    c.object = kLabelRejected;
    if (c.count < o.min_cluster_points) {
      ++out.rejected_small;
      continue;
    }
    if (c.count > o.max_cluster_points || (c.hi - c.lo).maxCoeff() > o.max_object_extent) {
      ++out.rejected_large;
      continue;
    }
    if (o.require_support) {
      const Vec3d q = c.sum / static_cast<double>(c.count) - ws.plane_origin;
      const Eigen::Vector2f q2(static_cast<float>(q.dot(ws.plane_e1)), static_cast<float>(q.dot(ws.plane_e2)));
      if (!inside_hull(ws, q2)) {
        ++out.rejected_unsupported;
        continue;
      }
    }
    // Keep the kMaxSceneObjects largest (insertion into `order`, largest first).
    std::size_t pos = kept;
    while (pos > 0 && ws.components[order[pos - 1]].count < c.count) --pos;
    if (pos >= capacity::kMaxSceneObjects) {
      ++out.dropped_capacity;
      continue;
    }
    if (kept == capacity::kMaxSceneObjects) {
      ++out.dropped_capacity;  // the smallest kept one falls out
      --kept;
    }
    for (std::size_t j = kept; j > pos; --j) order[j] = order[j - 1];
    order[pos] = static_cast<std::uint32_t>(ci);
    ++kept;
  }
  for (std::size_t k2 = 0; k2 < kept; ++k2) ws.components[order[k2]].object = static_cast<std::int32_t>(k2);
  // Specks and unreached candidates next to a kept cluster at its depth join it, a pixel
  // ring at a time: each step marks the pixels touching a cluster (a marked pixel does
  // not count as the cluster's yet), then moves them, so each step reaches one pixel
  // further. The depth range is the cluster's box as it grows, so a ring may reach 1 cm
  // beyond the last one: flying pixels step away from the object's edge towards the
  // background (measured: the range fixed before the first ring gives 0.66 mm, p90 10.2,
  // against 0.54 mm, p90 7.2). Only the pixels that may move are visited (listed once,
  // in ws.queue).
  if (o.absorb_specks > 0) {
    constexpr std::int32_t kMoved = -16;  // kMoved - to: marked to join component `to`
    std::size_t m = 0;
    for (std::size_t c = 0; c < nc; ++c) {
      const std::size_t i = cand[c];
      const std::int32_t l = ws.label[i];
      // In a rejected speck, or a candidate no cluster reached (a crease pixel); not a
      // grow-band pixel (measured: those add the table's, p90 7.2 -> 8.0 mm).
      if (l == kCandidate || (l >= 0 && ws.components[static_cast<std::size_t>(l)].object < 0))
        ws.queue[m++] = static_cast<std::uint32_t>(i);
    }
    for (int step = 0; step < o.absorb_specks && m > 0; ++step) {
      bool any = false;
      for (std::size_t k2 = 0; k2 < m; ++k2) {
        const std::size_t i = ws.queue[k2];
        const int v = static_cast<int>(rows.row(static_cast<std::uint32_t>(i)));
        const int u = static_cast<int>(i - static_cast<std::size_t>(v) * sw);
        std::int32_t to = -1;
        auto look = [&](std::size_t j) {
          const std::int32_t lj = ws.label[j];
          if (to >= 0 || lj < 0) return;
          const SceneWorkspace::Component& cj = ws.components[static_cast<std::size_t>(lj)];
          if (cj.object >= 0 && p[i].z() > cj.lo.z() - 0.01f && p[i].z() < cj.hi.z() + 0.01f) to = lj;
        };
        if (u > 0) look(i - 1);
        if (u + 1 < w) look(i + 1);
        if (v > 0) look(i - sw);
        if (v + 1 < h) look(i + sw);
        if (to < 0) continue;
        if (ws.label[i] >= 0) --ws.components[static_cast<std::size_t>(ws.label[i])].count;
        ws.label[i] = kMoved - to;
        any = true;
      }
      if (!any) break;
      std::size_t left = 0;
      for (std::size_t k2 = 0; k2 < m; ++k2) {
        const std::size_t i = ws.queue[k2];
        if (ws.label[i] > kMoved) {
          ws.queue[left++] = static_cast<std::uint32_t>(i);
          continue;
        }
        const std::int32_t to = kMoved - ws.label[i];
        const int v = static_cast<int>(rows.row(static_cast<std::uint32_t>(i)));
        absorb(ws.components[static_cast<std::size_t>(to)], i, static_cast<int>(i - static_cast<std::size_t>(v) * sw), v);
        ws.label[i] = to;
      }
      m = left;
    }
  }
  std::size_t first = 0;
  for (std::size_t k2 = 0; k2 < kept; ++k2) {
    SceneWorkspace::Component& c = ws.components[order[k2]];
    SceneObject obj;
    obj.points = c.count;
    obj.u0 = c.u0;
    obj.v0 = c.v0;
    obj.u1 = c.u1;
    obj.v1 = c.v1;
    obj.first = first;
    obj.label = static_cast<std::int32_t>(k2);
    obj.base_height = c.min_height;
    obj.top_height = c.max_height;
    obj.lo = c.lo;
    obj.hi = c.hi;
    first += c.count;
    out.objects.push_back(obj);
  }

  // 6. Final labels and the objects' points, object after object (a counting sort); the
  // candidates left (crease pixels no component reached) fall back to plane / background.
  const float pa = static_cast<float>(o.plane_band_a), pb = static_cast<float>(o.plane_band_b);
  std::size_t fill[capacity::kMaxSceneObjects] = {};
  for (std::size_t c = 0; c < nc; ++c) {
    const std::size_t i = cand[c];
    const std::int32_t l = ws.label[i];
    if (l == kCandidate || l == kWeak) {
      const float z = p[i].z();
      ws.label[i] = std::abs(ws.height[i]) < pa + pb * z * z ? kLabelPlane : kLabelBackground;
    } else if (l >= 0) {
      const std::int32_t obj = ws.components[static_cast<std::size_t>(l)].object;
      ws.label[i] = obj;
      if (obj >= 0) {
        const std::size_t oi = static_cast<std::size_t>(obj);
        ws.cluster_points[out.objects[oi].first + fill[oi]++] = p[i];
      }
    }
  }
  return {};
}

OccludedDirections occluded_directions(const OrganisedCloud& f, std::span<const std::int32_t> labels,
                                       std::int32_t self, const PixelBox& box, float zmax,
                                       std::span<float> out_u, std::span<float> out_v) {
  const std::size_t pixels = static_cast<std::size_t>(std::max(f.width, 0)) * static_cast<std::size_t>(std::max(f.height, 0));
  if (pixels == 0 || f.points.size() != pixels || labels.size() != pixels || box.u1 < box.u0 || box.v1 < box.v0)
    return {};
  const int grow = static_cast<int>(0.3 * std::max(box.u1 - box.u0, box.v1 - box.v0)) + 2;
  const int u0 = std::max(box.u0 - grow, 0), u1 = std::min(box.u1 + grow, f.width - 1);
  const int v0 = std::max(box.v0 - grow, 0), v1 = std::min(box.v1 + grow, f.height - 1);
  const std::size_t cap = std::min(out_u.size(), out_v.size());
  if (u1 < u0 || v1 < v0 || cap == 0) return {};
  constexpr float kMargin = 0.01f;
  // Another object's pixel hides this one where it is nearer than this one's farthest
  // point; any other reading is evidence of free space only when it lies behind the
  // object (the ray passed the object's place): at the object's depth it may be the
  // object itself, its flying pixels and the specks the segmentation cut off.
  const float near_other = zmax - kMargin, near_any = zmax + kMargin;
  // One pass over every stride-th pixel of the window, the stride so that the capacity
  // holds them all (the hull's cells are about a pixel; their 3 x 3 marking closes the
  // gaps of a stride of 2 or 3).
  const std::size_t area = static_cast<std::size_t>(u1 - u0 + 1) * static_cast<std::size_t>(v1 - v0 + 1);
  const int stride = static_cast<int>((area + cap - 1) / cap);
  const std::size_t fw = static_cast<std::size_t>(f.width);
  const std::size_t ww = static_cast<std::size_t>(u1 - u0 + 1);
  std::size_t n = 0;
  for (int v = v0; v <= v1; ++v) {
    const std::size_t row = static_cast<std::size_t>(v) * fw;
    // window pixel k = (v - v0) ww + (u - u0) is visited when k % stride == 0
    const std::size_t k0 = static_cast<std::size_t>(v - v0) * ww;
    const int phase = static_cast<int>((stride - k0 % stride) % stride);
    for (int u = u0 + phase; u <= u1; u += stride) {
      const std::size_t i = row + static_cast<std::size_t>(u);
      const std::int32_t l = labels[i];
      if (l == self || l == kLabelPlane || l == kLabelInvalid) continue;
      const Vec3f& q = f.points[i];
      if (!(q.z() < (l >= 0 ? near_other : near_any)) || !(q.z() > 0.0f)) continue;  // NaN too
      out_u[n] = q.x() / q.z();
      out_v[n] = q.y() / q.z();
      ++n;
    }
  }
  return OccludedDirections{out_u.data(), out_v.data(), n};
}

namespace {

/// Whether fit_object fits `obj` with the frame's hull and three starts.
bool fits_with_hull(const SceneOptions& o, const SceneObject& obj) {
  return o.frame_hull && obj.points >= o.frame_hull_min_points;
}

}  // namespace

void place_on_plane(Superquadric& sq, const ScenePlane& plane, double base_height, const SceneOptions& o) {
  const double n = plane.n.norm();
  if (!(n > 0.0) || !std::isfinite(n)) return;
  const SupportPlane support{plane.n / n, plane.d / n};
  // Standing on the table: resting on it, its top kept (an object standing on another
  // object keeps its fit). Then nothing passes below it (a solid fitted with the support
  // prior has been lifted by fit_multiscale already: nothing left to do).
  if (o.rest_max_gap > 0.0 && base_height < o.support_contact)
    rest_on(sq, support, o.rest_max_gap, std::cos(o.rest_max_tilt_deg * std::numbers::pi / 180.0));
  if (o.never_below_plane) lift_onto(sq, support);
}

void fit_object(const OrganisedCloud& cloud, const ScenePlane& plane, const SceneOptions& o, SceneWorkspace& ws,
                SceneObject& obj) {
  const PointSpan pts(ws.cluster_points + obj.first, obj.points);
  MultiscaleOptions fo = o.fit;
  if (fits_with_hull(o, obj)) {
    fo.silhouette = true;
    const std::size_t pixels = static_cast<std::size_t>(std::max(cloud.width, 0)) *
                               static_cast<std::size_t>(std::max(cloud.height, 0));
    if (obj.label >= 0 && pixels <= capacity::kMaxFramePixels)
      fo.occluded = occluded_directions(cloud, {ws.label, pixels}, obj.label, {obj.u0, obj.v0, obj.u1, obj.v1},
                                        obj.hi.z(), ws.occluded_u, ws.occluded_v);
  } else {
    fo.keep_starts = 1;
  }
  // The object stands on the plane (its lowest point lies within the height band) or on
  // another object (higher): only the first gets the support-plane prior.
  if (o.use_support_prior && obj.base_height < o.support_contact) {
    fo.support.enabled = true;
    fo.support.plane.normal = plane.n;
    fo.support.plane.d = plane.d;
  }
  auto r = fit_multiscale(pts, fo, ws.fit);
  if (r) {
    // Placed on the plane, and its error measured again, as the fit measured it, for the
    // solid it now is.
    place_on_plane(r->superquadric, plane, obj.base_height, o);
    r->error = evaluation_error(r->superquadric, ws.fit);
  }
  obj.fitted = r.has_value() && is_finite(*r);
  if (obj.fitted) {
    obj.fit = *r;
  } else {
    obj.fit_error = r ? Error{Errc::numerical_failure, 0, "non-finite fit"} : r.error();
  }
}

namespace {

/// Whether at least `fraction` of an even subsample (at most 256) of the n points lie
/// inside sq grown radially by 1 + margin: F(q) <= (1 + margin)^(2 / e1), the grown solid
/// lying inside the box (1 + margin) a. Stops once the answer is known.
bool mostly_inside(const Superquadric& sq, const Vec3f* pts, std::size_t n, double fraction, double margin) {
  constexpr std::size_t kSamples = 256;
  const std::size_t m = std::min(n, kSamples);
  if (m == 0) return false;
  const double grow = 1.0 + margin;
  const Vec3d box = grow * sq.a;
  const double f_max = std::pow(grow, 2.0 / sq.e1);
  const std::size_t need = std::max<std::size_t>(1, static_cast<std::size_t>(std::ceil(fraction * static_cast<double>(m))));
  std::size_t in = 0, out = 0;
  EvenSubsample each(n, m);
  for (std::size_t j = 0; j < m; ++j, each.next()) {
    const Vec3d q = sq.to_local(pts[each.index()].cast<double>());
    const bool inside = (q.cwiseAbs().array() <= box.array()).all() && sq.inside_outside_local(q) <= f_max;
    if (inside) {
      if (++in >= need) return true;
    } else if (++out > m - need) {
      return false;
    }
  }
  return false;
}

/// Object `part` (index j) joins object `host` (index i): see fit_scene_object.
void join(SceneWorkspace& ws, int width, SceneObject& host, std::size_t i, SceneObject& part) {
  const std::size_t w = static_cast<std::size_t>(width);
  for (int v = part.v0; v <= part.v1; ++v)
    for (int u = part.u0; u <= part.u1; ++u) {
      std::int32_t& l = ws.label[static_cast<std::size_t>(v) * w + static_cast<std::size_t>(u)];
      if (l == part.label) l = host.label;
    }
  host.part_points += part.points + part.part_points;
  host.u0 = std::min(host.u0, part.u0);
  host.v0 = std::min(host.v0, part.v0);
  host.u1 = std::max(host.u1, part.u1);
  host.v1 = std::max(host.v1, part.v1);
  host.lo = host.lo.cwiseMin(part.lo);
  host.hi = host.hi.cwiseMax(part.hi);
  host.base_height = std::min(host.base_height, part.base_height);
  host.top_height = std::max(host.top_height, part.top_height);
  part.part_of = static_cast<std::int32_t>(i);
  part.fitted = false;
}

}  // namespace

void fit_scene_object(const OrganisedCloud& cloud, const ScenePlane& plane, const SceneOptions& o, SceneWorkspace& ws,
                      SceneResult& out, std::size_t j) {
  if (j >= out.objects.size() || out.objects[j].part_of >= 0) return;  // a part stays one
  SceneObject& obj = out.objects[j];
  if (o.part_fraction > 0.0 && cloud.width > 0) {
    const Vec3f* pts = ws.cluster_points + obj.first;
    for (std::size_t i = 0; i < j; ++i) {
      SceneObject& host = out.objects[i];
      // Hosts: the objects fitted with the frame's hull (a one-start fit without it may
      // balloon into the hidden side, over a neighbour), whose pixel box touches the
      // part's (grown by 2 px).
      constexpr int kTouch = 2;
      const bool touch = obj.u0 <= host.u1 + kTouch && host.u0 <= obj.u1 + kTouch && obj.v0 <= host.v1 + kTouch &&
                         host.v0 <= obj.v1 + kTouch;
      if (!host.fitted || !fits_with_hull(o, host) || !touch ||
          !mostly_inside(host.fit.superquadric, pts, obj.points, o.part_fraction, o.part_margin))
        continue;
      join(ws, cloud.width, host, i, obj);
      return;
    }
  }
  fit_object(cloud, plane, o, ws, obj);
}

void fit_objects(const OrganisedCloud& cloud, const ScenePlane& plane, const SceneOptions& o, SceneWorkspace& ws,
                 SceneResult& out) {
  for (std::size_t j = 0; j < out.objects.size(); ++j) fit_scene_object(cloud, plane, o, ws, out, j);
}

std::size_t own_objects(const SceneResult& out) noexcept {
  std::size_t n = 0;
  for (const SceneObject& obj : out.objects) n += obj.part_of < 0;
  return n;
}

void conclude(SceneResult& out) {
  std::size_t fitted = 0;
  for (const SceneObject& obj : out.objects) fitted += obj.fitted;
  if (fitted > 0) {
    out.outcome = SceneOutcome::objects_found;
  } else if (out.has_plane) {
    out.outcome = SceneOutcome::nothing_on_plane;
  } else {
    out.outcome = out.valid_points == 0 ? SceneOutcome::no_valid_points : SceneOutcome::no_plane;
  }
}

Status analyse_scene(const OrganisedCloud& cloud, const SceneOptions& o, SceneWorkspace& ws,
                     SceneResult& out) {
  out.reset();
  SQPOSE_TRY(validate_view(cloud));
  SQPOSE_TRY(validate(o));
  auto plane = find_support_plane(cloud, o, ws);
  out.valid_points = ws.valid_points;
  if (!plane) {
    if (plane.error().code != Errc::not_found) return plane.error();
    conclude(out);
    return {};
  }
  out.has_plane = true;
  out.plane = *plane;
  SQPOSE_TRY(segment_objects(cloud, *plane, o, ws, out));
  fit_objects(cloud, *plane, o, ws, out);
  conclude(out);
  return {};
}

Result<Intrinsics> estimate_intrinsics(const OrganisedCloud& cloud) {
  SQPOSE_TRY(validate_view(cloud));
  // u = fx a + cx with a = x / z: ordinary least squares, likewise v.
  double su = 0, sa = 0, saa = 0, sau = 0, sv = 0, sb = 0, sbb = 0, sbv = 0;
  std::size_t m = 0;
  for (int v = 0; v < cloud.height; ++v)
    for (int u = 0; u < cloud.width; ++u) {
      const Vec3f& q = cloud.points[static_cast<std::size_t>(v) * static_cast<std::size_t>(cloud.width) + static_cast<std::size_t>(u)];
      if (!is_finite(q) || !(q.z() > 0.0f)) continue;
      const double a = double(q.x()) / q.z(), b = double(q.y()) / q.z();
      su += u;
      sa += a;
      saa += a * a;
      sau += a * u;
      sv += v;
      sb += b;
      sbb += b * b;
      sbv += b * v;
      ++m;
    }
  if (m < 100) return unexpected(Errc::too_few_points, "fewer than 100 valid pixels");
  const double dm = static_cast<double>(m);
  const double da = dm * saa - sa * sa, db = dm * sbb - sb * sb;
  if (!(da > 1e-12 * dm * dm) || !(db > 1e-12 * dm * dm))
    return unexpected(Errc::degenerate, "the pixels do not span the image");
  Intrinsics k;
  k.fx = (dm * sau - sa * su) / da;
  k.cx = (su - k.fx * sa) / dm;
  k.fy = (dm * sbv - sb * sv) / db;
  k.cy = (sv - k.fy * sb) / dm;
  if (Status st = validate(k, cloud.width, cloud.height); !st) return unexpected(st.error());
  return k;
}

}  // namespace sqpose::scene
