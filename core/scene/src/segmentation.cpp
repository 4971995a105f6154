// SPDX-License-Identifier: BSD-3-Clause
// The objects on the table plane (scene.hpp: segment_objects): the pixels above it,
// connected on the organised grid into clusters, the graspable ones kept. Every buffer is
// in the SceneWorkspace; nothing here allocates.
#include "sqpose/core/scene/scene.hpp"

#include "scene_internal.hpp"
#include "sqpose/core/math/row_divider.hpp"

#include <algorithm>
#include <cmath>
#include <limits>

namespace sqpose::scene {

using internal::inside_hull;
using internal::validate_view;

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

}  // namespace sqpose::scene
