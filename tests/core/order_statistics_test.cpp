// SPDX-License-Identifier: BSD-3-Clause
// tail_order_statistics against std::nth_element on a sorted copy, over the shapes of
// data its bins could get wrong: random, sorted, reversed, scan-ordered surfaces, many
// equal values, two values, a clump with far outliers, denormal-close spans, tiny arrays.
#include "sqpose/core/math/order_statistics.hpp"

#include <gtest/gtest.h>

#include <algorithm>
#include <cmath>
#include <limits>
#include <random>
#include <vector>

namespace sqpose {
namespace {

void expect_matches_sort(const std::vector<float>& v, std::size_t k, const char* what) {
  std::vector<float> sorted = v;
  std::sort(sorted.begin(), sorted.end());
  const std::vector<float> before = v;
  float lo = NAN, hi = NAN;
  tail_order_statistics(v.data(), v.size(), k, lo, hi);
  EXPECT_EQ(lo, sorted[k]) << what << " m=" << v.size() << " k=" << k;
  EXPECT_EQ(hi, sorted[v.size() - 1 - k]) << what << " m=" << v.size() << " k=" << k;
  EXPECT_EQ(v, before) << what << ": the input must not change";
}

std::vector<std::size_t> ranks(std::size_t m) {
  std::vector<std::size_t> k = {0, 1, m / 50, m / 4, m / 2, m - 1};
  k.erase(std::remove_if(k.begin(), k.end(), [m](std::size_t r) { return r >= m; }), k.end());
  return k;
}

TEST(TailOrderStatistics, MatchesSortingOnManyShapesOfData) {
  std::mt19937 g(11);
  std::uniform_real_distribution<float> u(-1.0f, 1.0f);
  std::normal_distribution<float> n01(0.0f, 1.0f);
  for (std::size_t m : {std::size_t{1}, std::size_t{2}, std::size_t{3}, std::size_t{7}, std::size_t{100},
                        std::size_t{513}, capacity::kQuantileSamples}) {
    std::vector<float> random(m), sorted(m), reversed(m), surface(m), equal(m, 0.25f), two(m), clump(m),
        tiny_span(m);
    for (std::size_t i = 0; i < m; ++i) {
      random[i] = u(g);
      sorted[i] = static_cast<float>(i) * 0.001f;
      reversed[i] = -sorted[i];
      // A scan line over a surface: slowly varying with noise, as the fits' samples are.
      surface[i] = 0.3f * std::sin(0.01f * static_cast<float>(i)) + 0.002f * n01(g);
      two[i] = (i % 3 == 0) ? -0.5f : 0.75f;
      clump[i] = i % 97 == 0 ? 1e6f * (i % 2 ? 1.0f : -1.0f) : 0.1f + 1e-6f * u(g);
      tiny_span[i] = 1.0f + static_cast<float>(i % 5) * std::numeric_limits<float>::epsilon();
    }
    for (std::size_t k : ranks(m)) {
      expect_matches_sort(random, k, "random");
      expect_matches_sort(sorted, k, "sorted");
      expect_matches_sort(reversed, k, "reversed");
      expect_matches_sort(surface, k, "surface");
      expect_matches_sort(equal, k, "equal");
      expect_matches_sort(two, k, "two values");
      expect_matches_sort(clump, k, "clump and outliers");
      expect_matches_sort(tiny_span, k, "span of a few ulps");
    }
  }
}

TEST(TailOrderStatistics, HugeSpansDoNotOverflowTheBins) {
  // max - min overflows to inf: the function falls back to plain selection.
  std::vector<float> v = {-3e38f, 3e38f, 0.0f, 1.0f, -1.0f};
  expect_matches_sort(v, 0, "overflowing span");
  expect_matches_sort(v, 1, "overflowing span");
  expect_matches_sort(v, 2, "overflowing span");
}

}  // namespace
}  // namespace sqpose
