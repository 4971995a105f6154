// SPDX-License-Identifier: BSD-3-Clause
// The scene pipeline (scene.hpp): the options' check, every stage in order
// (analyse_scene) and the frame's outcome. Nothing here allocates.
#include "sqpose/core/scene/scene.hpp"

#include "scene_internal.hpp"

#include <cmath>

namespace sqpose::scene {

using internal::validate_view;

const char* to_string(SceneOutcome o) noexcept {
  switch (o) {
    case SceneOutcome::objects_found: return "objects found";
    case SceneOutcome::no_valid_points: return "no pixel has a valid depth";
    case SceneOutcome::no_plane: return "no support plane";
    case SceneOutcome::nothing_on_plane: return "nothing graspable on the support plane";
  }
  return "unknown";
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
  auto plane = find_table_plane(cloud, o, ws);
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

}  // namespace sqpose::scene
