// SPDX-License-Identifier: BSD-3-Clause
// Voxel grid: see the header. The hash keeps each x row of voxels together (slot_of);
// linear probing at load factor <= 0.5.
#include "sqpose/core/voxel/voxel_grid.hpp"

#include <algorithm>
#include <cmath>

#include "sqpose/core/detail/kernel_clones.hpp"

namespace sqpose {
namespace {

constexpr std::int64_t kAxisCells = std::int64_t{1} << 21;
constexpr unsigned kSlotBits = [] {
  unsigned b = 0;
  while ((std::size_t{1} << b) < capacity::kVoxelHashSlots) ++b;
  return b;
}();

// The voxels of one row along x (a depth camera's scan line) hash to consecutive slots:
// Fibonacci hashing of the row's (y, z) plus x. Scan-ordered clouds then touch a few
// cache lines per row, and the next image rows revisit them, where hashing the whole key
// scattered every voxel over the 512 KB table. The voxels' order, hence every result, is
// the same (the slot only decides where a key is looked up).
inline std::size_t slot_of(std::uint64_t key) noexcept {
  constexpr std::uint64_t kX = static_cast<std::uint64_t>(kAxisCells - 1);
  const std::uint64_t row = key >> 21;  // (y, z)
  return static_cast<std::size_t>(((row * 0x9E3779B97F4A7C15ULL) >> (64 - kSlotBits)) + (key & kX)) &
         (capacity::kVoxelHashSlots - 1);
}

}  // namespace

Status VoxelGrid::begin(float leaf, const Vec3f& origin) {
  count_ = 0;
  boxed_ = false;
  if (!(leaf > 0.0f) || !std::isfinite(leaf)) return Status(Errc::invalid_argument, "voxel size must be > 0");
  if (!is_finite(origin)) return Status(Errc::invalid_argument, "voxel origin not finite");
  leaf_ = leaf;
  inv_leaf_ = 1.0f / leaf;
  origin_ = origin;
  if (++generation_ == 0) {  // wrapped after 2^32 builds: clear once
    for (auto& s : slots_) s.generation = 0;
    generation_ = 1;
  }
  return {};
}

bool VoxelGrid::add(const Vec3f& c, double sx, double sy, double sz, std::uint32_t weight) {
  std::uint64_t key;
  if (!key_of(c, key)) return false;  // insert() range-checked c: cannot happen
  return add_key(key, sx, sy, sz, weight) != kFull;
}

std::size_t VoxelGrid::add_key(std::uint64_t key, double sx, double sy, double sz, std::uint32_t weight) {
  std::size_t s = slot_of(key);
  constexpr std::size_t kMask = capacity::kVoxelHashSlots - 1;
  while (true) {
    Slot& slot = slots_[s];
    if (slot.generation != generation_) {
      if (count_ == capacity::kMaxVoxels) return kFull;
      slot = Slot{key, generation_, static_cast<std::uint32_t>(count_)};
      keys_[count_] = key;
      sum_x_[count_] = sx;
      sum_y_[count_] = sy;
      sum_z_[count_] = sz;
      points_[count_] = weight;
      return count_++;
    }
    if (slot.key == key) {
      sum_x_[slot.index] += sx;
      sum_y_[slot.index] += sy;
      sum_z_[slot.index] += sz;
      points_[slot.index] += weight;
      return slot.index;
    }
    s = (s + 1) & kMask;
  }
}

Status VoxelGrid::insert(const Vec3f& c, double sx, double sy, double sz, std::uint32_t weight) {
  // The packed key holds 21 bits per axis: refuse leaves too small for the cloud.
  const float max_span = static_cast<float>(kAxisCells / 2 - 1) * leaf_;
  const Vec3f d = c - origin_;
  if (std::abs(d.x()) >= max_span || std::abs(d.y()) >= max_span || std::abs(d.z()) >= max_span) {
    count_ = 0;
    return Status(Errc::out_of_range, "cloud too large for the voxel size");
  }
  if (!add(c, sx, sy, sz, weight)) {
    count_ = 0;
    return Status(Errc::capacity_exceeded, "more occupied voxels than capacity::kMaxVoxels");
  }
  return {};
}

template <typename PointAt>
Status VoxelGrid::build_points(std::size_t n, PointAt point_at, float leaf, const Vec3f& origin) {
  SQPOSE_TRY(begin(leaf, origin));
  for (std::size_t i = 0; i < n; ++i) {
    const Vec3f p = point_at(i);
    if (!is_finite(p)) continue;
    SQPOSE_TRY(insert(p, p.x(), p.y(), p.z(), 1));
  }
  return {};
}

Status VoxelGrid::build(PointSpan points, float leaf, const Vec3f& origin) {
  return build_points(points.size(), [&](std::size_t i) { return points[i]; }, leaf, origin);
}

namespace {

/// Packed voxel keys of a block of points known to lie in [origin, origin + span).
/// Offsets are clamped at 0, so truncation is floor; a centroid that rounding put an ulp
/// below the origin lands in cell 0.
SQPOSE_KERNEL_CLONES
void block_keys(const float* x, const float* y, const float* z, std::size_t m, const Vec3f& origin,
                float inv_leaf, std::uint64_t* keys) {
  constexpr std::uint64_t kBias = static_cast<std::uint64_t>(kAxisCells / 2);
  const float ox = origin.x(), oy = origin.y(), oz = origin.z();
  for (std::size_t i = 0; i < m; ++i) {
    const auto ix = static_cast<std::uint64_t>(static_cast<std::int32_t>(std::max(0.0f, (x[i] - ox) * inv_leaf))) + kBias;
    const auto iy = static_cast<std::uint64_t>(static_cast<std::int32_t>(std::max(0.0f, (y[i] - oy) * inv_leaf))) + kBias;
    const auto iz = static_cast<std::uint64_t>(static_cast<std::int32_t>(std::max(0.0f, (z[i] - oz) * inv_leaf))) + kBias;
    keys[i] = ix | (iy << 21) | (iz << 42);
  }
}

/// Whether the fast path's guarantee holds: `box` is finite, at or above the origin and
/// inside the key range at this leaf.
bool box_in_range(const VoxelGrid::Box& box, float leaf, const Vec3f& origin) {
  if (!(leaf > 0.0f) || !std::isfinite(leaf) || !is_finite(origin) || !is_finite(box.lo) || !is_finite(box.hi))
    return false;
  const float max_span = static_cast<float>(kAxisCells / 2 - 1) * leaf;
  for (int k = 0; k < 3; ++k)
    if (!(box.lo[k] >= origin[k] && box.hi[k] - origin[k] < max_span)) return false;
  return true;
}

}  // namespace

Status VoxelGrid::build(std::span<const float> x, std::span<const float> y, std::span<const float> z,
                        float leaf, const Vec3f& origin, const Box* box) {
  SQPOSE_ASSERT(x.size() == y.size() && x.size() == z.size());
  const std::size_t n = x.size();
  // Fast path, when the caller vouches for the points' box: keys in vectorised blocks
  // (truncation equals floor for non-negative offsets), only the hashing is scalar, and
  // a run of points in the same voxel (neighbours in scan order) skips even that.
  if (box == nullptr || !box_in_range(*box, leaf, origin))
    return build_points(n, [&](std::size_t i) { return Vec3f(x[i], y[i], z[i]); }, leaf, origin);

  SQPOSE_TRY(begin(leaf, origin));
  constexpr std::size_t kKeyBlock = 256;
  std::uint64_t keys[kKeyBlock];
  std::uint64_t last_key = ~std::uint64_t{0};  // no valid key has all 64 bits set
  std::size_t last = 0;
  for (std::size_t b = 0; b < n; b += kKeyBlock) {
    const std::size_t m = std::min(kKeyBlock, n - b);
    block_keys(x.data() + b, y.data() + b, z.data() + b, m, origin_, inv_leaf_, keys);
    for (std::size_t i = 0; i < m; ++i) {
      if (keys[i] == last_key) {
        sum_x_[last] += x[b + i];
        sum_y_[last] += y[b + i];
        sum_z_[last] += z[b + i];
        ++points_[last];
        continue;
      }
      const std::size_t v = add_key(keys[i], x[b + i], y[b + i], z[b + i], 1);
      if (v == kFull) {
        count_ = 0;
        return Status(Errc::capacity_exceeded, "more occupied voxels than capacity::kMaxVoxels");
      }
      last_key = keys[i];
      last = v;
    }
  }
  boxed_ = true;
  box_ = *box;
  return {};
}

Status VoxelGrid::build_from(const VoxelGrid& fine, float leaf, const Vec3f& origin) {
  SQPOSE_ASSERT(&fine != this);
  SQPOSE_TRY(begin(leaf, origin));
  // The fine centroids lie in the fine grid's box (up to an ulp of rounding, which
  // block_keys absorbs): when that box is in range, the same vectorised keys.
  if (fine.boxed_ && box_in_range(fine.box_, leaf, origin)) {
    constexpr std::size_t kKeyBlock = 256;
    std::uint64_t keys[kKeyBlock];
    float cx[kKeyBlock], cy[kKeyBlock], cz[kKeyBlock];
    for (std::size_t b = 0; b < fine.count_; b += kKeyBlock) {
      const std::size_t m = std::min(kKeyBlock, fine.count_ - b);
      fine.centroids({cx, m}, {cy, m}, {cz, m}, b);
      block_keys(cx, cy, cz, m, origin_, inv_leaf_, keys);
      for (std::size_t i = 0; i < m; ++i) {
        const std::size_t j = b + i;
        if (add_key(keys[i], fine.sum_x_[j], fine.sum_y_[j], fine.sum_z_[j], fine.points_[j]) == kFull) {
          count_ = 0;
          return Status(Errc::capacity_exceeded, "more occupied voxels than capacity::kMaxVoxels");
        }
      }
    }
    boxed_ = true;
    box_ = fine.box_;
    return {};
  }
  for (std::size_t i = 0; i < fine.count_; ++i)
    SQPOSE_TRY(insert(fine.centroid(i), fine.sum_x_[i], fine.sum_y_[i], fine.sum_z_[i], fine.points_[i]));
  return {};
}

std::size_t VoxelGrid::find_key(std::uint64_t key) const noexcept {
  std::size_t s = slot_of(key);
  constexpr std::size_t kMask = capacity::kVoxelHashSlots - 1;
  while (slots_[s].generation == generation_) {  // the load factor keeps an empty slot
    if (slots_[s].key == key) return slots_[s].index;
    s = (s + 1) & kMask;
  }
  return npos;
}

bool VoxelGrid::key_of(const Vec3f& p, std::uint64_t& key) const noexcept {
  // Cells relative to the origin, biased by half the axis range so that truncation
  // (one instruction) is floor; points below the origin still get a valid cell. The
  // fast path's block_keys() agree for points at or above the origin, the only ones it
  // takes.
  constexpr double kBias = static_cast<double>(kAxisCells / 2);
  const double cx = (p.x() - origin_.x()) * inv_leaf_ + kBias;
  const double cy = (p.y() - origin_.y()) * inv_leaf_ + kBias;
  const double cz = (p.z() - origin_.z()) * inv_leaf_ + kBias;
  constexpr double kTop = static_cast<double>(kAxisCells);
  if (!(cx >= 0.0 && cx < kTop && cy >= 0.0 && cy < kTop && cz >= 0.0 && cz < kTop)) return false;  // NaN too
  // Through int64: one conversion instruction (the value is in range).
  const auto ix = static_cast<std::uint64_t>(static_cast<std::int64_t>(cx));
  const auto iy = static_cast<std::uint64_t>(static_cast<std::int64_t>(cy));
  const auto iz = static_cast<std::uint64_t>(static_cast<std::int64_t>(cz));
  key = ix | (iy << 21) | (iz << 42);
  return true;
}

std::size_t VoxelGrid::find(const Vec3f& p) const noexcept {
  std::uint64_t key;
  return count_ > 0 && key_of(p, key) ? find_key(key) : npos;
}

void VoxelGrid::neighbourhood_counts(std::span<std::uint32_t> out) const noexcept {
  constexpr std::uint64_t kAxisMask = static_cast<std::uint64_t>(kAxisCells - 1);
  constexpr auto kLast = static_cast<std::uint64_t>(kAxisCells - 1);
  const std::size_t m = std::min(out.size(), count_);
  for (std::size_t i = 0; i < m; ++i) {
    const std::uint64_t key0 = keys_[i];
    const std::uint64_t c[3] = {key0 & kAxisMask, (key0 >> 21) & kAxisMask, (key0 >> 42) & kAxisMask};
    std::uint32_t sum = 0;
    for (int dz = -1; dz <= 1; ++dz) {
      if ((dz < 0 && c[2] == 0) || (dz > 0 && c[2] == kLast)) continue;
      for (int dy = -1; dy <= 1; ++dy) {
        if ((dy < 0 && c[1] == 0) || (dy > 0 && c[1] == kLast)) continue;
        for (int dx = -1; dx <= 1; ++dx) {
          if ((dx < 0 && c[0] == 0) || (dx > 0 && c[0] == kLast)) continue;
          const std::uint64_t key = (c[0] + dx) | ((c[1] + dy) << 21) | ((c[2] + dz) << 42);
          const std::size_t v = (dx | dy | dz) == 0 ? i : find_key(key);
          if (v != npos) sum += points_[v];
        }
      }
    }
    out[i] = sum;
  }
}

void VoxelGrid::centroids(std::span<float> x, std::span<float> y, std::span<float> z,
                          std::size_t first) const noexcept {
  SQPOSE_ASSERT(first <= count_);
  const std::size_t m = std::min(x.size(), count_ - first);
  SQPOSE_ASSERT(y.size() >= m && z.size() >= m);
  for (std::size_t i = 0; i < m; ++i) {
    const double inv = 1.0 / points_[first + i];
    x[i] = static_cast<float>(sum_x_[first + i] * inv);
    y[i] = static_cast<float>(sum_y_[first + i] * inv);
    z[i] = static_cast<float>(sum_z_[first + i] * inv);
  }
}

}  // namespace sqpose
