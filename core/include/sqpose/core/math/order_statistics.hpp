// SPDX-License-Identifier: BSD-3-Clause
// Exact tail order statistics of a small array without std::nth_element's unpredictable
// branches: one pass bins the values, the bin that holds the wanted rank is found from
// the counts, and only that bin's values are selected among. The fits' robust extents
// (the 2 % and 98 % quantiles along six directions of 1,024 sampled points) go through it.
#pragma once

#include <cstddef>

#include "sqpose/core/capacity.hpp"

namespace sqpose {

/// Sets `lo` to the k-th smallest and `hi` to the k-th largest of v[0, m) (0-based,
/// k < m <= capacity::kQuantileSamples): exactly the values std::nth_element would put at
/// positions k and m - 1 - k. v is not modified. The values must be finite (otherwise the
/// results are values of v, but unspecified ones). Linear time; allocation: none (a few
/// kilobytes of stack).
void tail_order_statistics(const float* v, std::size_t m, std::size_t k, float& lo, float& hi) noexcept;

}  // namespace sqpose
