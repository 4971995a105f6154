// SPDX-License-Identifier: BSD-3-Clause
// Multi-object table scenes (table_scene.hpp): shapes drawn like the single-object samples,
// placed on the table one after another (against an earlier object or free), kept apart by
// a separating-axis test on support distances, rendered by the Kinect model.
#include "sqpose/synth/table_scene.hpp"

#include <algorithm>
#include <array>
#include <cmath>
#include <numbers>

#include <Eigen/Geometry>

#include "sqpose/synth/random.hpp"

namespace sqpose::synth {
namespace {

constexpr std::uint64_t kStreamScene = 0x5343454e;  // "SCEN"
constexpr std::uint64_t kStreamRender = 0x52454e44;

constexpr double deg(double d) { return d * std::numbers::pi / 180.0; }

// A solid of random shape and orientation with its lowest point on the plane through
// the origin with normal n, centred above `foot`.
Superquadric draw_object(Rng& rng, const TableSceneOptions& o, const Vec3d& n, const Vec3d& h1,
                         const Vec3d& h2) {
  Superquadric sq;
  const double band = 0.25 * (o.max_exponent - o.min_exponent);
  auto squarish = [&] { return rng.uniform(o.min_exponent, o.min_exponent + band); };
  auto roundish = [&] { return rng.uniform(o.max_exponent - band, o.max_exponent); };
  switch (rng.below(4)) {
    case 0: sq.e1 = squarish(); sq.e2 = squarish(); break;
    case 1: sq.e1 = squarish(); sq.e2 = roundish(); break;
    case 2: sq.e1 = roundish(); sq.e2 = roundish(); break;
    default: sq.e1 = rng.uniform(o.min_exponent, o.max_exponent); sq.e2 = rng.uniform(o.min_exponent, o.max_exponent); break;
  }
  std::array<double, 3> ax{};
  for (double& x : ax) x = rng.uniform(o.min_semi_axis, o.max_semi_axis);
  std::sort(ax.begin(), ax.end());
  ax[2] = std::max(ax[2], 1.25 * ax[1]);  // a3 the longest, as in the single-object set
  sq.a = Vec3d(ax[0], ax[1], ax[2]);
  if (rng.bernoulli(0.5)) std::swap(sq.a.x(), sq.a.y());
  const double yaw = rng.uniform(0.0, 2.0 * std::numbers::pi);
  const Vec3d along = std::cos(yaw) * h1 + std::sin(yaw) * h2;
  Vec3d x, y, z;
  if (rng.bernoulli(o.lying_probability)) {  // lying on its x axis
    z = along;
    x = n;
    y = z.cross(x);
  } else {
    z = n;
    x = along;
    y = z.cross(x);
  }
  sq.R.col(0) = x;
  sq.R.col(1) = y;
  sq.R.col(2) = z;
  return sq;
}

// True when the two solids are separated along the horizontal line of their centres.
bool apart(const Superquadric& a, const Superquadric& b, const Vec3d& n, double margin) {
  Vec3d u = b.t - a.t;
  u -= n.dot(u) * n;
  const double dist = u.norm();
  if (dist < 1e-6) return false;
  u /= dist;
  return dist >= support_distance(a, u) + support_distance(b, -u) + margin;
}

}  // namespace

TableScene make_table_scene(std::uint64_t seed, const TableSceneOptions& o) {
  Rng rng(derive_seed(seed, kStreamScene));
  TableScene out;
  out.camera = o.camera;
  const KinectModel& cam = o.camera;
  const double el = deg(rng.uniform(o.min_elevation_deg, o.max_elevation_deg));
  const Vec3d n(0.0, -std::cos(el), -std::sin(el));
  const Vec3d h1 = (Vec3d::UnitX() - n.x() * n).normalized();
  const Vec3d h2 = n.cross(h1);
  const Vec3d centre = rng.uniform(o.min_distance, o.max_distance) * Vec3d::UnitZ();
  out.scene.table = Plane{n, -n.dot(centre)};  // the table passes through the group centre

  const int count = o.min_objects + static_cast<int>(rng.below(static_cast<std::uint64_t>(
                                        std::max(1, o.max_objects - o.min_objects + 1))));
  auto in_view = [&](const Superquadric& sq) {
    if (sq.t.z() < 0.3) return false;
    const double u = cam.fx * sq.t.x() / sq.t.z() + cam.cx, v = cam.fy * sq.t.y() / sq.t.z() + cam.cy;
    return u > 0.15 * cam.width && u < 0.85 * cam.width && v > 0.15 * cam.height && v < 0.85 * cam.height;
  };
  for (int k = 0; k < count; ++k) {
    for (int attempt = 0; attempt < 200; ++attempt) {
      Superquadric sq = draw_object(rng, o, n, h1, h2);
      const double lift = support_distance(sq, -n);
      const bool touch = k > 0 && rng.bernoulli(o.touch_probability);
      Vec3d foot;
      if (touch) {
        const Superquadric& other = out.scene.objects[rng.below(static_cast<std::uint64_t>(k))];
        const double phi = rng.uniform(0.0, 2.0 * std::numbers::pi);
        const Vec3d u = std::cos(phi) * h1 + std::sin(phi) * h2;
        sq.t = Vec3d::Zero();
        const double sep = support_distance(other, u) + support_distance(sq, -u);
        // `other`'s centre projected onto the table, then out by the separation.
        const Vec3d other_foot = other.t - out.scene.table.signed_distance(other.t) * n;
        foot = other_foot + (sep + 1e-4) * u;
      } else {
        const double r = o.spread * std::sqrt(rng.uniform());
        const double phi = rng.uniform(0.0, 2.0 * std::numbers::pi);
        foot = centre + r * (std::cos(phi) * h1 + std::sin(phi) * h2);
      }
      sq.t = foot + lift * n;
      bool ok = in_view(sq) && (foot - centre).norm() < 1.5 * o.spread;
      for (const Superquadric& other : out.scene.objects)
        ok = ok && apart(other, sq, n, touch ? 0.0 : 0.01);
      if (ok) {
        out.scene.objects.push_back(sq);
        out.touching.push_back(touch);
        break;
      }
    }
  }
  out.frame = render(out.scene, cam, derive_seed(seed, kStreamRender));
  return out;
}

SegmentationScore score_segmentation(std::span<const int> truth, int objects,
                                     std::span<const int> cluster, int clusters,
                                     std::size_t min_object_pixels) {
  SegmentationScore s;
  const std::size_t no = static_cast<std::size_t>(std::max(objects, 0));
  const std::size_t nc = static_cast<std::size_t>(std::max(clusters, 0));
  s.clusters = nc;
  s.match.assign(no, -1);
  // overlap[o * nc + c]: pixels of object o in cluster c.
  std::vector<std::size_t> overlap(no * nc, 0), object_size(no, 0), cluster_size(nc, 0);
  const std::size_t n = std::min(truth.size(), cluster.size());
  for (std::size_t i = 0; i < n; ++i) {
    const int t = truth[i], c = cluster[i];
    const bool has_t = t >= 0 && static_cast<std::size_t>(t) < no;
    const bool has_c = c >= 0 && static_cast<std::size_t>(c) < nc;
    if (has_t) ++object_size[static_cast<std::size_t>(t)];
    if (has_c) ++cluster_size[static_cast<std::size_t>(c)];
    if (has_t && has_c) ++overlap[static_cast<std::size_t>(t) * nc + static_cast<std::size_t>(c)];
  }
  for (std::size_t t = 0; t < no; ++t) {
    if (object_size[t] < min_object_pixels || object_size[t] == 0) continue;
    ++s.objects;
    std::size_t pure_parts = 0;
    for (std::size_t c = 0; c < nc; ++c) {
      const std::size_t ov = overlap[t * nc + c];
      const bool pure = 2 * ov >= cluster_size[c] && ov > 0;
      pure_parts += pure;
      if (pure && 2 * ov >= object_size[t] && s.match[t] < 0) {
        s.match[t] = static_cast<int>(c);
        ++s.found;
      }
    }
    s.over_segmented += pure_parts >= 2;
  }
  for (std::size_t c = 0; c < nc; ++c) {
    std::size_t majority_of = 0;
    bool pure = false;
    for (std::size_t t = 0; t < no; ++t) {
      if (object_size[t] < min_object_pixels || object_size[t] == 0) continue;
      const std::size_t ov = overlap[t * nc + c];
      majority_of += 2 * ov >= object_size[t] && ov > 0;
      pure = pure || (2 * ov >= cluster_size[c] && ov > 0);
    }
    s.under_segmented += majority_of >= 2;
    s.spurious += !pure && cluster_size[c] > 0;
  }
  return s;
}

}  // namespace sqpose::synth
