// SPDX-License-Identifier: BSD-3-Clause
// What one view tells about the hidden side: the camera saw the object only inside its
// silhouette, so every point of the solid must project inside it (a ray through a pixel
// outside the silhouette passed the object's place and hit something behind, unless an
// occluder stood in front). A solid that balloons into the hidden side, away from the
// camera, sticks out of the silhouette of an oblique view: this is the one-view visual
// hull as a penalty.
//
// SilhouetteField holds the silhouette of a cloud seen from a pinhole camera at the
// cloud frame's origin looking along +z (a depth camera's own frame, as the Kinect
// clouds are): the points' directions (x/z, y/z) rasterised on a fixed grid over their
// bounding box (with a margin), closed by a dilation of about one point spacing, and the
// chamfer distance of every cell to the silhouette. Fixed size, no allocation.
#pragma once

#include <cstddef>
#include <cstdint>

#include "sqpose/core/capacity.hpp"
#include "sqpose/core/types.hpp"

namespace sqpose {

/// Directions (u, v) = (x/z, y/z) in the camera frame where something stood in front of
/// the object (a neighbour in a scene): the object may be hidden there, so the field
/// counts them as inside the silhouette. The caller owns the arrays.
struct OccludedDirections {
  const float* u = nullptr;
  const float* v = nullptr;
  std::size_t n = 0;
};

class SilhouetteField {
 public:
  static constexpr int kSide = static_cast<int>(capacity::kSilhouetteSide);

  /// Rasterises (an even subsample of at most capacity::kSilhouettePoints of) the n
  /// points (cloud frame: p = offset + scale * (x, y, z)[i]). False (and valid() false)
  /// when the view does not apply: fewer than 32 points, a point at or behind the camera
  /// plane (z <= 0), or a silhouette spanning more than 90 degrees. With `occluded`, the
  /// cells of those directions and their 8 neighbours join the silhouette after its
  /// dilation (a distance of 0 there: no evidence of free space). With `front_depths`,
  /// also the nearest depths of nearest_depth() (else it answers +inf).
  bool build(const float* x, const float* y, const float* z, std::size_t n, const Vec3d& offset, double scale,
             const OccludedDirections& occluded = {}, bool front_depths = false);

  bool valid() const noexcept { return valid_; }
  /// The typical depth of the points (their median z, cloud units).
  double depth() const noexcept { return depth_; }

  /// How far the direction (u, v) = (x/z, y/z) lies outside the silhouette, in cloud
  /// units at depth() (0 inside), and its gradient in (u, v). Continuous (bilinear),
  /// growing linearly beyond the grid.
  double distance(double u, double v, double& d_du, double& d_dv) const noexcept;
  /// distance() of n directions at once, the same values to the bit (one loop that
  /// vectorises): d[i] and its gradient (d_du[i], d_dv[i]) for (u[i], v[i]).
  void distances(const double* u, const double* v, std::size_t n, double* d, double* d_du,
                 double* d_dv) const noexcept;

  /// Free space in front: the least depth z (cloud units) of the points whose directions
  /// lie within about one point spacing of the cell nearest (u, v) — the camera saw
  /// through everything nearer along that ray. +inf where no point is that near (outside
  /// the silhouette, an unbuilt field or one built without front_depths, directions
  /// beyond the grid).
  float nearest_depth(double u, double v) const noexcept;

 private:
  void box_threshold(int r, int at_least);
  void chamfer();
  void window_min(int r);
  /// The cells of the occluded directions and their 8 neighbours join mask_ (cell (0, 0)
  /// starts at (cu0, cv0); inv_h the inverse cell size).
  void join_occluded(const OccludedDirections& occluded, float cu0, float cv0, float inv_h);

  float dist_[kSide * kSide];          ///< cells to the silhouette (0 inside)
  float near_[kSide * kSide];          ///< nearest_depth() of each cell (+inf: none)
  std::uint8_t mask_[kSide * kSide];   ///< scratch: the rasterised silhouette
  std::uint8_t hit_[(kSide + 2) * (kSide + 2)];  ///< scratch: occluded cells, one-cell border
  double u0_ = 0.0, v0_ = 0.0;         ///< direction of cell (0, 0)'s centre
  double h_ = 1.0;                     ///< cell size (tan units)
  double depth_ = 1.0;
  bool valid_ = false;
  bool near_valid_ = false;
};

}  // namespace sqpose
