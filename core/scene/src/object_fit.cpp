// SPDX-License-Identifier: BSD-3-Clause
// A superquadric per object (scene.hpp: fit_objects): the frame's occluded directions for
// its hull, the fit, its placement on the table plane, and the clusters that join a fitted
// object as its parts. Nothing here allocates.
#include "sqpose/core/scene/scene.hpp"

#include "sqpose/core/fit/support_plane.hpp"
#include "sqpose/core/math/even_subsample.hpp"

#include <algorithm>
#include <cmath>
#include <numbers>

namespace sqpose::scene {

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

}  // namespace sqpose::scene
