// SPDX-License-Identifier: BSD-3-Clause
// The objects on the table plane (scene.hpp: segment_objects): the pixels above it,
// connected on the organised grid into clusters, the graspable ones kept. The steps, in
// order: mark the candidates, mark the concave creases, flood fill, join the crease pixels,
// grow into the weak band, select the objects, absorb the specks, emit the objects and
// gather their points. Every buffer is in the SceneWorkspace; nothing here allocates.
#include "sqpose/core/scene/scene.hpp"

#include "scene_internal.hpp"
#include "sqpose/core/math/row_divider.hpp"

#include <algorithm>
#include <cmath>
#include <limits>

namespace sqpose::scene {
namespace {

using internal::inside_hull;
using internal::validate_view;

// Labels of the pixels while the steps run (beside the kLabel* and component indices).
constexpr std::int32_t kCandidate = -5;  // above the plane, not yet in a component
constexpr std::int32_t kWeak = -6;       // in the grow band, not yet in a component
constexpr std::int32_t kMoved = -16;     // kMoved - to: marked to join component `to`

struct Pixel {
  int u, v;
};

/// The frame as the steps see it: the organised grid and its points, the candidate pixels
/// (find_table_plane's list, in scan order) and the depth-step rule between neighbours.
struct Grid {
  const Vec3f* points;
  int width, height;
  std::size_t row_step;  ///< the index step from a pixel to the one below it (width)
  RowDivider rows;
  const std::uint32_t* candidates;
  std::size_t candidate_count;
  float jump_a, jump_b;

  /// The pixel of index i.
  [[gnu::always_inline]] Pixel at(std::size_t i) const {
    const int v = static_cast<int>(rows.row(static_cast<std::uint32_t>(i)));
    return {static_cast<int>(i - static_cast<std::size_t>(v) * row_step), v};
  }
  /// Neighbours i and j join: no depth step between them.
  [[gnu::always_inline]] bool joins(std::size_t i, std::size_t j) const {
    const float zi = points[i].z(), zj = points[j].z();
    const float zm = std::min(zi, zj);
    return std::abs(zi - zj) < jump_a + jump_b * zm * zm;
  }
};

/// Calls visit(j, pj) for each 4-neighbour j, at pj, of pixel i at px that lies in the
/// frame: left, right, above, below.
template <typename Visit>
[[gnu::always_inline]] inline void for_each_neighbour(const Grid& g, std::size_t i, Pixel px, Visit&& visit) {
  if (px.u > 0) visit(i - 1, Pixel{px.u - 1, px.v});
  if (px.u + 1 < g.width) visit(i + 1, Pixel{px.u + 1, px.v});
  if (px.v > 0) visit(i - g.row_step, Pixel{px.u, px.v - 1});
  if (px.v + 1 < g.height) visit(i + g.row_step, Pixel{px.u, px.v + 1});
}

/// A component of no pixel yet.
SceneWorkspace::Component empty_component(const Grid& g) {
  SceneWorkspace::Component c{};
  c.u0 = g.width;
  c.v0 = g.height;
  c.u1 = c.v1 = -1;
  c.lo = Vec3f::Constant(std::numeric_limits<float>::infinity());
  c.hi = -c.lo;
  c.sum = Vec3d::Zero();
  c.min_height = std::numeric_limits<float>::infinity();
  c.max_height = -c.min_height;
  return c;
}

/// Adds the pixel at px, with point q and height above the plane, to component c. Always
/// inlined, like the grid's helpers: it runs for every pixel of every component.
[[gnu::always_inline]] inline void add_pixel(SceneWorkspace::Component& c, const Vec3f& q, float height, Pixel px) {
  ++c.count;
  c.u0 = std::min(c.u0, px.u);
  c.u1 = std::max(c.u1, px.u);
  c.v0 = std::min(c.v0, px.v);
  c.v1 = std::max(c.v1, px.v);
  c.lo = c.lo.cwiseMin(q);
  c.hi = c.hi.cwiseMax(q);
  c.sum += q.cast<double>();
  c.min_height = std::min(c.min_height, height);
  c.max_height = std::max(c.max_height, height);
}

/// 1. Candidates: the valid pixels in the object height band; below it, in the grow band,
/// the weak ones (listed by the plane search; every other pixel keeps its invalid /
/// plane / background label).
void mark_candidates(const Grid& g, const SceneOptions& o, SceneWorkspace& ws) {
  const float oa = static_cast<float>(o.object_height_a), ob = static_cast<float>(o.object_height_b);
  for (std::size_t c = 0; c < g.candidate_count; ++c) {
    const std::size_t i = g.candidates[c];
    const float z = g.points[i].z();
    ws.label[i] = ws.height[i] > oa + ob * z * z ? kCandidate : kWeak;
  }
}

/// 2. Concave creases (ws.crease, for every candidate): the point lies behind the chord of
/// its neighbours crease_step pixels away (1/z is affine along a 3D line's image, so the
/// chord's depth here is the harmonic mean of the ends').
void mark_creases(const Grid& g, const SceneOptions& o, SceneWorkspace& ws) {
  const Vec3f* p = g.points;
  const int k = o.crease_step;
  const float ca = static_cast<float>(o.crease_a), cb = static_cast<float>(o.crease_b);
  for (std::size_t c = 0; c < g.candidate_count; ++c) {
    const std::size_t i = g.candidates[c];
    bool crease = false;
    if (k > 0) {
      const Pixel px = g.at(i);
      const float zi = p[i].z();
      const float thr = ca + cb * zi * zi;
      // Both ends on the same surface as i (no depth edge in between); NaN ends fail.
      const float jmp = (g.jump_a + g.jump_b * zi * zi) * static_cast<float>(k);
      auto behind = [&](std::size_t a, std::size_t b) {
        const float za = p[a].z(), zb = p[b].z();
        if (!(std::abs(za - zi) <= jmp && std::abs(zb - zi) <= jmp)) return false;
        const float zc = 2.0f / (ws.inv_z[a] + ws.inv_z[b]);  // 1 / z from find_table_plane
        return zi - zc > thr;
      };
      const std::size_t ku = static_cast<std::size_t>(k), kv = static_cast<std::size_t>(k) * g.row_step;
      if (px.u >= k && px.u + k < g.width) crease = behind(i - ku, i + ku);
      if (!crease && px.v >= k && px.v + k < g.height) crease = behind(i - kv, i + kv);
    }
    ws.crease[i] = crease;
  }
}

/// 3. Flood fills the non-crease candidates into components (ws.components; past
/// kMaxSceneComponents their pixels are labelled rejected and they count as dropped).
void flood_fill(const Grid& g, SceneWorkspace& ws, SceneResult& out) {
  ws.component_count = 0;
  out.clusters = 0;
  out.dropped_capacity = 0;
  for (std::size_t sc = 0; sc < g.candidate_count; ++sc) {
    const std::size_t seed = g.candidates[sc];
    if (ws.label[seed] != kCandidate || ws.crease[seed]) continue;
    const bool keep = ws.component_count < capacity::kMaxSceneComponents;
    const std::int32_t id = keep ? static_cast<std::int32_t>(ws.component_count) : kLabelRejected;
    SceneWorkspace::Component c = empty_component(g);
    std::size_t head = 0, tail = 0;
    ws.queue[tail++] = static_cast<std::uint32_t>(seed);
    ws.label[seed] = id;
    while (head < tail) {
      const std::size_t i = ws.queue[head++];
      const Pixel px = g.at(i);
      add_pixel(c, g.points[i], ws.height[i], px);
      for_each_neighbour(g, i, px, [&](std::size_t j, Pixel) {
        if (ws.label[j] == kCandidate && !ws.crease[j] && g.joins(i, j)) {
          ws.label[j] = id;
          ws.queue[tail++] = static_cast<std::uint32_t>(j);
        }
      });
    }
    if (keep) {
      ws.components[ws.component_count++] = c;
    } else {
      ++out.dropped_capacity;
    }
    ++out.clusters;
  }
}

/// 4. The pixels labelled `open` join the component that reaches them first, at most
/// `levels` pixels out: a breadth-first search, level by level, from every component pixel
/// next to one (in scan order).
void spread(const Grid& g, SceneWorkspace& ws, std::int32_t open, int levels) {
  std::size_t head = 0, tail = 0;
  for (std::size_t c = 0; c < g.candidate_count; ++c) {
    const std::size_t i = g.candidates[c];
    if (!(ws.label[i] >= 0)) continue;
    bool next_to_open = false;
    for_each_neighbour(g, i, g.at(i), [&](std::size_t j, Pixel) { next_to_open |= ws.label[j] == open; });
    if (next_to_open) ws.queue[tail++] = static_cast<std::uint32_t>(i);
  }
  for (int level = 0; level < levels && head < tail; ++level) {
    const std::size_t level_end = tail;
    while (head < level_end) {
      const std::size_t i = ws.queue[head++];
      const std::int32_t id = ws.label[i];
      for_each_neighbour(g, i, g.at(i), [&](std::size_t j, Pixel pj) {
        if (ws.label[j] == open && g.joins(i, j)) {
          ws.label[j] = id;
          ws.queue[tail++] = static_cast<std::uint32_t>(j);
          add_pixel(ws.components[static_cast<std::size_t>(id)], g.points[j], ws.height[j], pj);
        }
      });
    }
  }
}

/// Whether component c may be an object (size limits, centre over the plane's inliers);
/// when not, counts it in out's reject counts.
bool graspable(const SceneWorkspace::Component& c, const SceneOptions& o, const SceneWorkspace& ws,
               SceneResult& out) {
  if (c.count < o.min_cluster_points) {
    ++out.rejected_small;
    return false;
  }
  if (c.count > o.max_cluster_points || (c.hi - c.lo).maxCoeff() > o.max_object_extent) {
    ++out.rejected_large;
    return false;
  }
  if (o.require_support) {
    const Vec3d q = c.sum / static_cast<double>(c.count) - ws.plane_origin;
    const Eigen::Vector2f q2(static_cast<float>(q.dot(ws.plane_e1)), static_cast<float>(q.dot(ws.plane_e2)));
    if (!inside_hull(ws, q2)) {
      ++out.rejected_unsupported;
      return false;
    }
  }
  return true;
}

/// 5. Which components are objects: the kMaxSceneObjects largest graspable ones, whose
/// indices go into order (largest first) and whose Component::object becomes their index
/// there (the others': kLabelRejected). Returns how many.
std::size_t select_objects(const SceneOptions& o, SceneWorkspace& ws, std::uint32_t* order, SceneResult& out) {
  out.rejected_small = out.rejected_large = out.rejected_unsupported = 0;
  std::size_t kept = 0;
  for (std::size_t ci = 0; ci < ws.component_count; ++ci) {
    SceneWorkspace::Component& c = ws.components[ci];
    c.object = kLabelRejected;
    if (!graspable(c, o, ws, out)) continue;
    // Insertion into `order`, largest first.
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
  for (std::size_t k = 0; k < kept; ++k) ws.components[order[k]].object = static_cast<std::int32_t>(k);
  return kept;
}

/// Marks (kMoved - to) each listed pixel ws.queue[0, m) that touches a kept component
/// `to` at its depth (its box's, 1 cm margin), leaving its own component. Returns whether
/// any was marked.
bool mark_ring(const Grid& g, SceneWorkspace& ws, std::size_t m) {
  bool any = false;
  for (std::size_t k = 0; k < m; ++k) {
    const std::size_t i = ws.queue[k];
    const float zi = g.points[i].z();
    std::int32_t to = -1;
    for_each_neighbour(g, i, g.at(i), [&](std::size_t j, Pixel) {
      const std::int32_t lj = ws.label[j];
      if (to >= 0 || lj < 0) return;
      const SceneWorkspace::Component& cj = ws.components[static_cast<std::size_t>(lj)];
      if (cj.object >= 0 && zi > cj.lo.z() - 0.01f && zi < cj.hi.z() + 0.01f) to = lj;
    });
    if (to < 0) continue;
    if (ws.label[i] >= 0) --ws.components[static_cast<std::size_t>(ws.label[i])].count;
    ws.label[i] = kMoved - to;
    any = true;
  }
  return any;
}

/// Moves the marked pixels of ws.queue[0, m) into their components and keeps the others
/// listed. Returns how many are left.
std::size_t move_ring(const Grid& g, SceneWorkspace& ws, std::size_t m) {
  std::size_t left = 0;
  for (std::size_t k = 0; k < m; ++k) {
    const std::size_t i = ws.queue[k];
    if (ws.label[i] > kMoved) {
      ws.queue[left++] = static_cast<std::uint32_t>(i);
      continue;
    }
    const std::int32_t to = kMoved - ws.label[i];
    add_pixel(ws.components[static_cast<std::size_t>(to)], g.points[i], ws.height[i], g.at(i));
    ws.label[i] = to;
  }
  return left;
}

/// Specks and unreached candidates next to a kept component at its depth join it, a pixel
/// ring at a time, `rings` at most: each ring marks the pixels touching a component (a
/// marked pixel does not count as the component's yet), then moves them, so each ring
/// reaches one pixel further. The depth range is the component's box as it grows, so a
/// ring may reach 1 cm beyond the last one: flying pixels step away from the object's edge
/// towards the background. Only the pixels that may move are visited (listed once, in
/// ws.queue).
void absorb_specks(const Grid& g, int rings, SceneWorkspace& ws) {
  std::size_t m = 0;
  for (std::size_t c = 0; c < g.candidate_count; ++c) {
    const std::size_t i = g.candidates[c];
    const std::int32_t l = ws.label[i];
    // In a rejected speck, or a candidate no component reached (a crease pixel); not a
    // grow-band pixel (those would add the table's).
    if (l == kCandidate || (l >= 0 && ws.components[static_cast<std::size_t>(l)].object < 0))
      ws.queue[m++] = static_cast<std::uint32_t>(i);
  }
  for (int ring = 0; ring < rings && m > 0; ++ring) {
    if (!mark_ring(g, ws, m)) break;
    m = move_ring(g, ws, m);
  }
}

/// out.objects from the kept components, in `order`; their points will be
/// SceneWorkspace::cluster_points[first, first + points), object after object.
void emit_objects(const SceneWorkspace& ws, const std::uint32_t* order, std::size_t kept, SceneResult& out) {
  out.objects.clear();
  std::size_t first = 0;
  for (std::size_t k = 0; k < kept; ++k) {
    const SceneWorkspace::Component& c = ws.components[order[k]];
    SceneObject obj;
    obj.points = c.count;
    obj.u0 = c.u0;
    obj.v0 = c.v0;
    obj.u1 = c.u1;
    obj.v1 = c.v1;
    obj.first = first;
    obj.label = static_cast<std::int32_t>(k);
    obj.base_height = c.min_height;
    obj.top_height = c.max_height;
    obj.lo = c.lo;
    obj.hi = c.hi;
    first += c.count;
    out.objects.push_back(obj);
  }
}

/// 6. Final labels and the objects' points, object after object (a counting sort); the
/// candidates left (crease pixels no component reached) fall back to plane / background.
void gather_points(const Grid& g, const SceneOptions& o, SceneWorkspace& ws, const SceneResult& out) {
  const float pa = static_cast<float>(o.plane_band_a), pb = static_cast<float>(o.plane_band_b);
  std::size_t fill[capacity::kMaxSceneObjects] = {};
  for (std::size_t c = 0; c < g.candidate_count; ++c) {
    const std::size_t i = g.candidates[c];
    const std::int32_t l = ws.label[i];
    if (l == kCandidate || l == kWeak) {
      const float z = g.points[i].z();
      ws.label[i] = std::abs(ws.height[i]) < pa + pb * z * z ? kLabelPlane : kLabelBackground;
    } else if (l >= 0) {
      const std::int32_t obj = ws.components[static_cast<std::size_t>(l)].object;
      ws.label[i] = obj;
      if (obj >= 0) {
        const std::size_t oi = static_cast<std::size_t>(obj);
        ws.cluster_points[out.objects[oi].first + fill[oi]++] = g.points[i];
      }
    }
  }
}

}  // namespace

Status segment_objects(const OrganisedCloud& cloud, const ScenePlane& plane,
                       const SceneOptions& o, SceneWorkspace& ws, SceneResult& out) {
  SQPOSE_TRY(validate_view(cloud));
  SQPOSE_TRY(validate(o));
  (void)plane;  // ws.height and ws.above hold the distances to it (find_table_plane)
  const Grid g{cloud.points.data(),
               cloud.width,
               cloud.height,
               static_cast<std::size_t>(cloud.width),
               RowDivider(static_cast<std::uint32_t>(cloud.width)),  // validate_view: w >= 1, w h <= kMaxFramePixels
               ws.above,
               ws.above_count,
               static_cast<float>(o.jump_a),
               static_cast<float>(o.jump_b)};
  mark_candidates(g, o, ws);
  mark_creases(g, o, ws);
  flood_fill(g, ws, out);
  // Crease pixels join the component that reaches them first, so creases cut connections
  // but lose no points (after the flood fill, the candidates left are the crease pixels).
  spread(g, ws, kCandidate, std::numeric_limits<int>::max());
  // Hysteresis: weak pixels join the component that reaches them first, at most
  // grow_steps pixels out.
  if (o.grow_steps > 0) spread(g, ws, kWeak, o.grow_steps);
  std::uint32_t order[capacity::kMaxSceneObjects];
  const std::size_t kept = select_objects(o, ws, order, out);
  if (o.absorb_specks > 0) absorb_specks(g, o.absorb_specks, ws);
  emit_objects(ws, order, kept, out);
  gather_points(g, o, ws, out);
  return {};
}

}  // namespace sqpose::scene
