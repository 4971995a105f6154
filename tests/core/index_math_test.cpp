// SPDX-License-Identifier: BSD-3-Clause
// RowDivider and EvenSubsample against the divisions they replace.
#include <gtest/gtest.h>

#include <cstdint>

#include "sqpose/core/capacity.hpp"
#include "sqpose/core/math/even_subsample.hpp"
#include "sqpose/core/math/row_divider.hpp"

namespace sqpose {
namespace {

TEST(RowDivider, EveryPixelOfEveryFrameShapeGetsTheQuotient) {
  constexpr std::uint32_t kMax = static_cast<std::uint32_t>(capacity::kMaxFramePixels);
  // Small widths, the Kinect's and other cameras' widths and their neighbours, primes, the
  // one-row frame; each frame as tall as the capacity allows, every index checked.
  const std::uint32_t widths[] = {1,   2,   3,    5,    7,    64,   159,  160,  161,  319, 320,
                                  321, 479, 480,  511,  512,  639,  640,  641,  1023, 1280,
                                  1920, 4093, 65536, kMax / 2, kMax - 1, kMax};
  std::uint64_t checked = 0;
  for (const std::uint32_t w : widths) {
    const RowDivider d(w);
    const std::uint32_t n = (kMax / w) * w;
    std::uint32_t bad = 0;
    for (std::uint32_t i = 0; i < n; ++i) bad += (d.row(i) != i / w) | (d.column(i) != i % w);
    EXPECT_EQ(bad, 0u) << "width " << w;
    checked += n;
  }
  EXPECT_GT(checked, 8'000'000u);
}

TEST(EvenSubsample, EveryIndexIsTheQuotientFromAnyFirst) {
  auto check = [](std::size_t n, std::size_t m, std::size_t first) {
    EvenSubsample e(n, m, first);
    std::size_t bad = 0;
    for (std::size_t j = first; j < m; ++j, e.next()) bad += e.index() != j * n / m;
    return bad;
  };
  // Every n, m up to 64 (m <= n: a subsample; m > n too: repeated indices) from 0 and from
  // a middle j; then the sizes the fits and the hull use.
  for (std::size_t n = 1; n <= 64; ++n)
    for (std::size_t m = 1; m <= 64; ++m) {
      EXPECT_EQ(check(n, m, 0), 0u) << n << " " << m;
      EXPECT_EQ(check(n, m, m / 2), 0u) << n << " " << m;
    }
  for (const std::size_t n : {8192u, 8193u, 14897u, 120000u, 307200u})
    for (const std::size_t m : {255u, 512u, 1024u, 4096u, 8191u, 8192u}) EXPECT_EQ(check(n, m, 0), 0u) << n << " " << m;
}

}  // namespace
}  // namespace sqpose
