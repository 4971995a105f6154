// SPDX-License-Identifier: BSD-3-Clause
// Tail order statistics: see the header. The bins are monotonic in the value
// (subtracting the minimum, scaling by a positive constant and truncating never reverse
// an order), so every value of a lower bin is smaller than every value of a higher one,
// and the k-th smallest is the (k - values in lower bins)-th smallest of its bin. Tails
// are sparse, so that bin holds few values.
#include "sqpose/core/math/order_statistics.hpp"

#include <algorithm>
#include <cmath>
#include <cstdint>

#include "sqpose/core/status.hpp"

namespace sqpose {
namespace {

constexpr int kBins = 256;

/// Copies the values of v whose bin is b into out (branch-free); returns how many.
std::size_t gather_bin(const float* v, const std::uint8_t* bin, std::size_t m, int b, float* out) noexcept {
  std::size_t j = 0;
  for (std::size_t i = 0; i < m; ++i) {
    out[j] = v[i];
    j += static_cast<std::size_t>(bin[i] == b);
  }
  return j;
}

}  // namespace

void tail_order_statistics(const float* v, std::size_t m, std::size_t k, float& lo, float& hi) noexcept {
  SQPOSE_ASSERT(k < m && m <= capacity::kQuantileSamples);
  float scratch[capacity::kQuantileSamples];
  float vmin = v[0], vmax = v[0];
  for (std::size_t i = 1; i < m; ++i) {
    vmin = std::min(vmin, v[i]);
    vmax = std::max(vmax, v[i]);
  }
  const float span = vmax - vmin;
  if (!(span > 0.0f) || !std::isfinite(span)) {
    // All equal, or not finite: nth_element on a copy decides.
    std::copy(v, v + m, scratch);
    std::nth_element(scratch, scratch + k, scratch + m);
    lo = scratch[k];
    std::nth_element(scratch, scratch + (m - 1 - k), scratch + m);
    hi = scratch[m - 1 - k];
    return;
  }
  // Truncation lands in [0, kBins]; the maximum (and whatever rounds up to kBins) joins
  // the top bin.
  const float scale = static_cast<float>(kBins) / span;
  std::uint8_t bin[capacity::kQuantileSamples];
  for (std::size_t i = 0; i < m; ++i)
    bin[i] = static_cast<std::uint8_t>(std::min(static_cast<int>((v[i] - vmin) * scale), kBins - 1));
  // Four interleaved histograms: neighbouring values share bins, and one counter would
  // serialise on its own increments.
  std::uint32_t part[4][kBins] = {};
  std::size_t i = 0;
  for (; i + 4 <= m; i += 4)
    for (int p = 0; p < 4; ++p) ++part[p][bin[i + p]];
  for (; i < m; ++i) ++part[0][bin[i]];
  std::uint32_t count[kBins];
  for (int b = 0; b < kBins; ++b) count[b] = part[0][b] + part[1][b] + part[2][b] + part[3][b];
  // The bins that hold rank k from below and from above, and the rank inside each.
  std::size_t below = 0;
  int b_lo = 0;
  while (below + count[b_lo] <= k) below += count[b_lo++];
  std::size_t above = 0;
  int b_hi = kBins - 1;
  while (above + count[b_hi] <= k) above += count[b_hi--];
  const std::size_t r_lo = k - below;
  const std::size_t r_hi = count[b_hi] - 1 - (k - above);  // ascending, inside its bin

  std::size_t n = gather_bin(v, bin, m, b_lo, scratch);
  std::nth_element(scratch, scratch + r_lo, scratch + n);
  lo = scratch[r_lo];
  n = gather_bin(v, bin, m, b_hi, scratch);
  std::nth_element(scratch, scratch + r_hi, scratch + n);
  hi = scratch[r_hi];
}

}  // namespace sqpose
