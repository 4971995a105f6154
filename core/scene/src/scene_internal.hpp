// SPDX-License-Identifier: BSD-3-Clause
// What the scene's stages share (scene.hpp's implementation only: not installed, not API):
// the check of an organised view, the NaN of an invalid pixel and the test of a point
// against the table plane's inlier hull.
#pragma once

#include <cstddef>
#include <limits>

#include "sqpose/core/scene/scene.hpp"

namespace sqpose::scene::internal {

inline constexpr float kNaN = std::numeric_limits<float>::quiet_NaN();

inline Status validate_view(const OrganisedCloud& c) {
  if (c.width <= 0 || c.height <= 0) return Status(Errc::invalid_argument, "empty frame");
  const std::size_t n = static_cast<std::size_t>(c.width) * static_cast<std::size_t>(c.height);
  if (n > capacity::kMaxFramePixels)
    return Status(Errc::capacity_exceeded, "frame larger than kMaxFramePixels");
  if (c.points.size() != n) return Status(Errc::invalid_argument, "point count is not width * height");
  return {};
}

/// (a - o) x (b - o): > 0 when o, a, b turn counter-clockwise.
inline double cross2(const Eigen::Vector2f& o, const Eigen::Vector2f& a, const Eigen::Vector2f& b) {
  return double(a.x() - o.x()) * double(b.y() - o.y()) - double(a.y() - o.y()) * double(b.x() - o.x());
}

/// Whether q (plane coordinates) lies inside the inlier hull ws.hull (counter-clockwise).
inline bool inside_hull(const SceneWorkspace& ws, const Eigen::Vector2f& q) {
  if (ws.hull_size < 3) return false;
  for (std::size_t i = 0; i < ws.hull_size; ++i) {
    const Eigen::Vector2f& a = ws.hull[i];
    const Eigen::Vector2f& b = ws.hull[(i + 1) % ws.hull_size];
    if (cross2(a, b, q) < 0) return false;
  }
  return true;
}

}  // namespace sqpose::scene::internal
