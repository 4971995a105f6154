// SPDX-License-Identifier: BSD-3-Clause
// A voxel grid that reduces a cloud to the centroid of each occupied voxel (the
// down-sampling of Duncan et al., ICRA 2013, sec. III-B). Fixed capacity, open-addressing
// hash with generation stamps (nothing to clear between calls), linear time, and no
// allocation: the object is large (see sizeof) and meant to live in a workspace created
// once at start-up.
#pragma once

#include <cstddef>
#include <cstdint>
#include <span>

#include "sqpose/core/capacity.hpp"
#include "sqpose/core/status.hpp"
#include "sqpose/core/types.hpp"

namespace sqpose {

class VoxelGrid {
 public:
  VoxelGrid() = default;
  VoxelGrid(const VoxelGrid&) = delete;
  VoxelGrid& operator=(const VoxelGrid&) = delete;

  /// Voxelises the finite points of `points` with cubic voxels of edge `leaf` whose
  /// lattice starts at `origin` (use the cloud's minimum corner). Non-finite points are
  /// skipped. Allocation: none. Linear in points.size().
  /// \return Errc::invalid_argument if leaf is not finite and > 0,
  ///         Errc::out_of_range if the cloud spans more than 2^21 voxels along an axis,
  ///         Errc::capacity_exceeded if more than capacity::kMaxVoxels voxels are occupied
  ///         (the grid is then empty).
  Status build(PointSpan points, float leaf, const Vec3f& origin);
  /// An axis-aligned box.
  struct Box {
    Vec3f lo, hi;
  };
  /// The same over three coordinate arrays of equal length (structure of arrays). With
  /// `box`, the caller guarantees that every point is finite and inside it; the grid then
  /// skips its per-point checks (a box outside the key range takes the checked path).
  Status build(std::span<const float> x, std::span<const float> y, std::span<const float> z,
               float leaf, const Vec3f& origin, const Box* box = nullptr);

  /// Voxelises another grid's voxels (each weighted by its point count, assigned by its
  /// centroid) at a coarser `leaf`: the coarse centroids equal the point centroids except
  /// for points whose fine voxel straddles a coarse boundary. Linear in fine.size().
  /// Same errors as build().
  Status build_from(const VoxelGrid& fine, float leaf, const Vec3f& origin);

  std::size_t size() const noexcept { return count_; }
  float leaf() const noexcept { return leaf_; }
  /// Centroid of voxel i (i < size()), in insertion order.
  Vec3f centroid(std::size_t i) const noexcept {
    const double inv = 1.0 / points_[i];  // as centroids(): the same values
    return Vec3f(static_cast<float>(sum_x_[i] * inv), static_cast<float>(sum_y_[i] * inv),
                 static_cast<float>(sum_z_[i] * inv));
  }
  /// Number of input points in voxel i.
  std::uint32_t points_in(std::size_t i) const noexcept { return points_[i]; }
  /// "No voxel" (find()).
  static constexpr std::size_t npos = ~std::size_t{0};
  /// The index of the voxel that holds `p` (the cell build() puts it in), or npos when
  /// that voxel is empty or `p` is outside the lattice. Allocation: none.
  std::size_t find(const Vec3f& p) const noexcept;
  /// For each voxel i < size() (as many as `out` holds): the points in it and in its 26
  /// face-, edge- and corner-neighbours, the local density of a radius-outlier filter.
  /// 27 lookups per voxel. Allocation: none.
  void neighbourhood_counts(std::span<std::uint32_t> out) const noexcept;
  /// Writes the centroids of voxels first, first + 1, ... as three coordinate arrays
  /// (structure of arrays, for the fit kernels): as many as the spans hold, up to
  /// size(). Allocation: none.
  void centroids(std::span<float> x, std::span<float> y, std::span<float> z,
                 std::size_t first = 0) const noexcept;

 private:
  Status begin(float leaf, const Vec3f& origin);
  template <typename PointAt>
  Status build_points(std::size_t n, PointAt point_at, float leaf, const Vec3f& origin);
  // Range-checks c, then adds it; on failure the grid is emptied.
  Status insert(const Vec3f& c, double sx, double sy, double sz, std::uint32_t weight);
  // Adds `weight` points with coordinate sums (sx, sy, sz) at centroid c. False when full.
  bool add(const Vec3f& c, double sx, double sy, double sz, std::uint32_t weight);
  // The voxel's index, or kFull when a new voxel does not fit.
  std::size_t add_key(std::uint64_t key, double sx, double sy, double sz, std::uint32_t weight);
  // The voxel of `key`, or npos.
  std::size_t find_key(std::uint64_t key) const noexcept;
  // The packed key of p's cell (add() and find() use it); false outside the lattice.
  bool key_of(const Vec3f& p, std::uint64_t& key) const noexcept;
  static constexpr std::size_t kFull = ~std::size_t{0};

  struct Slot {
    std::uint64_t key;
    std::uint32_t generation;
    std::uint32_t index;
  };
  Slot slots_[capacity::kVoxelHashSlots] = {};
  double sum_x_[capacity::kMaxVoxels];
  double sum_y_[capacity::kMaxVoxels];
  double sum_z_[capacity::kMaxVoxels];
  std::uint32_t points_[capacity::kMaxVoxels];
  std::uint64_t keys_[capacity::kMaxVoxels];  ///< each voxel's packed cell
  std::size_t count_ = 0;
  std::uint32_t generation_ = 0;
  float leaf_ = 0.0f;
  float inv_leaf_ = 0.0f;
  Vec3f origin_ = Vec3f::Zero();
  bool boxed_ = false;  ///< built through a vouched-for box (build_from may reuse it)
  Box box_{};
};

}  // namespace sqpose
