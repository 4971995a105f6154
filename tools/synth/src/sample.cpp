// SPDX-License-Identifier: BSD-3-Clause
// Random single-object samples: shape and pose drawing, resting the solid on the table by
// its exact support distance, rendering (kinect.cpp) and an imperfect segmentation (table
// bleeding, attached flying pixels, missing pixels). Pure functions of the seed.
#include "sqpose/synth/sample.hpp"

#include <algorithm>
#include <array>
#include <cmath>
#include <limits>
#include <numbers>

#include <Eigen/Geometry>

#include "sqpose/synth/random.hpp"

namespace sqpose::synth {
namespace {

// Sub-stream ids of a sample's seed.
constexpr std::uint64_t kStreamSpec = 0x53504543;     // "SPEC"
constexpr std::uint64_t kStreamRender = 0x52454e44;   // "REND"
constexpr std::uint64_t kStreamSegment = 0x53454747;  // "SEGG"
constexpr std::uint64_t kStreamRedraw = 0x52445257;   // "RDRW"
constexpr std::uint64_t kStreamOutlier = 0x4f55544c;  // "OUTL"

constexpr double deg(double d) { return d * std::numbers::pi / 180.0; }

// Keeps the segmenter's pick of the pixels near object 0 (see SampleOptions).
std::vector<Vec3f> segment(const DepthFrame& f, const KinectModel& cam,
                           const SampleOptions& opt, std::uint64_t seed) {
  const std::uint16_t obj = object_label(0);
  int u0 = f.width, u1 = -1, v0 = f.height, v1 = -1;
  for (int v = 0; v < f.height; ++v) {
    for (int u = 0; u < f.width; ++u) {
      if (f.label[f.index(u, v)] != obj) continue;
      u0 = std::min(u0, u);
      u1 = std::max(u1, u);
      v0 = std::min(v0, v);
      v1 = std::max(v1, v);
    }
  }
  std::vector<Vec3f> points;
  if (u1 < 0) return points;
  const int r = opt.imperfect_segmentation ? std::max(1, opt.bleed_radius_px) : 0;
  // Whether an object pixel lies within Chebyshev distance `radius` of (u, v).
  auto near_object = [&](int u, int v, int radius) {
    for (int vv = std::max(0, v - radius); vv <= std::min(f.height - 1, v + radius); ++vv)
      for (int uu = std::max(0, u - radius); uu <= std::min(f.width - 1, u + radius); ++uu)
        if (f.label[f.index(uu, vv)] == obj) return true;
    return false;
  };
  Rng rng(seed);
  for (int v = std::max(0, v0 - r); v <= std::min(f.height - 1, v1 + r); ++v) {
    for (int u = std::max(0, u0 - r); u <= std::min(f.width - 1, u1 + r); ++u) {
      const std::size_t i = f.index(u, v);
      const double draw = rng.uniform();
      if (f.depth[i] <= 0.0f) continue;
      bool keep = false;
      if (f.label[i] == obj) {
        keep = !opt.imperfect_segmentation || draw >= opt.drop_probability;
      } else if (opt.imperfect_segmentation && f.label[i] == label_table) {
        if ((f.flags[i] & pixel_flag::flying) != 0 && near_object(u, v, 1)) {
          keep = true;  // a flying pixel hanging off the object's edge
        } else {
          keep = draw < opt.bleed_probability && near_object(u, v, opt.bleed_radius_px);
        }
      }
      if (keep) points.push_back(pixel_point(cam, u, v, f.depth[i]).cast<float>());
    }
  }
  return points;
}

}  // namespace

SampleSpec draw_spec(std::uint64_t seed, const SampleOptions& opt) {
  Rng rng(derive_seed(seed, kStreamSpec));
  SampleSpec s;
  // Shape family: 0 near-box, 1 near-cylinder, 2 near-ellipsoid, 3 anything.
  const double e_lo = opt.min_exponent, e_hi = opt.max_exponent;
  const double band = 0.25 * (e_hi - e_lo);
  auto squarish = [&] { return rng.uniform(e_lo, e_lo + band); };
  auto roundish = [&] { return rng.uniform(e_hi - band, e_hi); };
  switch (rng.below(4)) {
    case 0: s.e1 = squarish(); s.e2 = squarish(); break;
    case 1: s.e1 = squarish(); s.e2 = roundish(); break;
    case 2: s.e1 = roundish(); s.e2 = roundish(); break;
    default: s.e1 = rng.uniform(e_lo, e_hi); s.e2 = rng.uniform(e_lo, e_hi); break;
  }
  // Semi-axes: the longest (a3) at least min_elongation times the second.
  std::array<double, 3> ax{};
  for (int attempt = 0;; ++attempt) {
    for (double& x : ax) x = rng.uniform(opt.min_semi_axis, opt.max_semi_axis);
    std::sort(ax.begin(), ax.end());
    if (ax[2] >= opt.min_elongation * ax[1]) break;
    if (attempt == 1000) {  // unattainable options: stretch the longest
      ax[2] = opt.min_elongation * ax[1];
      break;
    }
  }
  const bool flip = rng.bernoulli(0.5);
  s.semi_axes = Vec3d(flip ? ax[1] : ax[0], flip ? ax[0] : ax[1], ax[2]);
  const bool lying = rng.bernoulli(opt.lying_probability);
  const int side = static_cast<int>(rng.below(2));
  s.up_axis = lying ? side : 2;
  s.yaw = rng.uniform(0.0, 2.0 * std::numbers::pi);
  s.distance = rng.uniform(opt.min_distance, opt.max_distance);
  s.elevation_deg = rng.uniform(opt.min_elevation_deg, opt.max_elevation_deg);
  s.camera_roll_deg = rng.uniform(-opt.max_camera_roll_deg, opt.max_camera_roll_deg);
  s.offset_u_px = rng.uniform(-1.0, 1.0) * opt.max_image_offset * 0.5 * opt.camera.width;
  s.offset_v_px = rng.uniform(-1.0, 1.0) * opt.max_image_offset * 0.5 * opt.camera.height;
  return s;
}

RenderedSample render_sample(const SampleSpec& spec, std::uint64_t seed,
                             const SampleOptions& opt) {
  const KinectModel& cam = opt.camera;
  // Table normal in the camera frame: the optical axis is `elevation` below horizontal,
  // then the camera rolls about it.
  const double el = deg(spec.elevation_deg), roll = deg(spec.camera_roll_deg);
  const Vec3d n0(0.0, -std::cos(el), -std::sin(el));
  const Vec3d n(n0.x() * std::cos(roll) - n0.y() * std::sin(roll),
                n0.x() * std::sin(roll) + n0.y() * std::cos(roll), n0.z());
  const Vec3d h1 = (Vec3d::UnitX() - n.x() * n).normalized();
  const Vec3d h2 = n.cross(h1);
  const Vec3d along = std::cos(spec.yaw) * h1 + std::sin(spec.yaw) * h2;

  Superquadric sq;
  sq.a = spec.semi_axes;
  sq.e1 = spec.e1;
  sq.e2 = spec.e2;
  Vec3d x, y, z;
  if (spec.up_axis == 0) {  // lying, object x up
    z = along;
    x = n;
    y = z.cross(x);
  } else if (spec.up_axis == 1) {  // lying, object y up
    z = along;
    y = n;
    x = y.cross(z);
  } else {  // standing
    z = n;
    x = along;
    y = z.cross(x);
  }
  sq.R.col(0) = x;
  sq.R.col(1) = y;
  sq.R.col(2) = z;
  const Vec3d ray = Vec3d(spec.offset_u_px / cam.fx, spec.offset_v_px / cam.fy, 1.0).normalized();
  sq.t = spec.distance * ray;
  // The plane through the solid's lowest point.
  const double drop = support_distance(sq, -n);
  const Plane table{n, -n.dot(sq.t) + drop};

  RenderedSample out;
  out.spec = spec;
  out.scene.objects = {sq};
  out.scene.table = table;
  out.frame = render(out.scene, cam, derive_seed(seed, kStreamRender));
  out.sample.points = segment(out.frame, cam, opt, derive_seed(seed, kStreamSegment));
  out.sample.truth = sq;
  out.sample.table = table;
  out.sample.seed = seed;
  out.sample.lying = spec.up_axis != 2;
  return out;
}

RenderedSample make_rendered_sample(std::uint64_t seed, const SampleOptions& opt) {
  RenderedSample r;
  for (std::uint64_t attempt = 0; attempt < 1000; ++attempt) {
    const std::uint64_t s = attempt == 0 ? seed : derive_seed(seed ^ kStreamRedraw, attempt);
    r = render_sample(draw_spec(s, opt), s, opt);
    const std::size_t count = r.sample.points.size();
    if (count >= opt.min_points && count <= opt.max_points) break;
  }
  r.sample.seed = seed;
  return r;
}

ObjectSample make_object_sample(std::uint64_t seed, const SampleOptions& opt) {
  return make_rendered_sample(seed, opt).sample;
}

std::vector<ObjectSample> make_object_set(int count, std::uint64_t seed,
                                          const SampleOptions& opt) {
  std::vector<ObjectSample> set;
  set.reserve(static_cast<std::size_t>(std::max(count, 0)));
  for (int i = 0; i < count; ++i)
    set.push_back(make_object_sample(derive_seed(seed, static_cast<std::uint64_t>(i)), opt));
  return set;
}

ObjectSample demo_sample() { return render_sample(SampleSpec{}, demo_seed).sample; }

std::size_t add_uniform_outliers(ObjectSample& sample, double fraction, std::uint64_t seed) {
  if (sample.points.empty() || !(fraction > 0.0)) return 0;
  Vec3f lo = Vec3f::Constant(std::numeric_limits<float>::infinity()), hi = -lo;
  for (const Vec3f& p : sample.points) {
    lo = lo.cwiseMin(p);
    hi = hi.cwiseMax(p);
  }
  const Vec3d centre = 0.5 * (lo + hi).cast<double>();
  const Vec3d half = 0.6 * (hi - lo).cast<double>();  // 1.2 x the box, about its centre
  const auto count =
      static_cast<std::size_t>(std::llround(fraction * static_cast<double>(sample.points.size())));
  Rng rng(derive_seed(seed, kStreamOutlier));
  sample.points.reserve(sample.points.size() + count);
  for (std::size_t k = 0; k < count; ++k) {
    Vec3d p;
    for (int i = 0; i < 3; ++i) p[i] = centre[i] + half[i] * rng.uniform(-1.0, 1.0);
    sample.points.push_back(p.cast<float>());
  }
  return count;
}

}  // namespace sqpose::synth
