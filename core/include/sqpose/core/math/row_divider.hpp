// SPDX-License-Identifier: BSD-3-Clause
// The row of a pixel index without a division. The scene's passes over the organised grid
// turn each candidate pixel's index into (u, v) several times; an integer division by a
// width known only at run time costs several times a multiply and a shift.
#pragma once

#include <cstdint>

#include "sqpose/core/capacity.hpp"

namespace sqpose {

/// floor(i / w) as (i * m) >> 40 with m = floor(2^40 / w) + 1. With m = 2^40 / w + e,
/// 0 < e <= 1, (i * m) / 2^40 = i / w + i e / 2^40, and the floor is i / w's while
/// i e / 2^40 < 1 / w, which i * w < 2^40 guarantees. Every pixel of a frame within the
/// capacity qualifies (i < w h, so i w < (w h)^2 <= kMaxFramePixels^2 < 2^40), and i * m
/// < 2^19 * (2^40 + 1) fits 64 bits.
class RowDivider {
 public:
  static constexpr int kShift = 40;
  static_assert(static_cast<std::uint64_t>(capacity::kMaxFramePixels) * capacity::kMaxFramePixels <
                    (std::uint64_t{1} << kShift),
                "RowDivider is exact only for i * w < 2^40");
  static_assert(capacity::kMaxFramePixels < (std::size_t{1} << 23), "i * m must fit 64 bits");

  /// w: the grid's width, 1 <= w <= kMaxFramePixels.
  explicit constexpr RowDivider(std::uint32_t w) noexcept
      : w_(w), m_((std::uint64_t{1} << kShift) / (w > 0 ? w : 1) + 1) {}

  /// floor(i / w) for i < kMaxFramePixels.
  constexpr std::uint32_t row(std::uint32_t i) const noexcept {
    return static_cast<std::uint32_t>((std::uint64_t{i} * m_) >> kShift);
  }
  /// i mod w for i < kMaxFramePixels.
  constexpr std::uint32_t column(std::uint32_t i) const noexcept { return i - row(i) * w_; }

 private:
  std::uint32_t w_;
  std::uint64_t m_;
};

}  // namespace sqpose
