// SPDX-License-Identifier: BSD-3-Clause
// The indices of an even subsample without a division per index.
#pragma once

#include <cstddef>

namespace sqpose {

/// The indices floor(j n / m) for j = first, first + 1, ... (an even subsample of m of n
/// items), one after another with an add and a compare instead of a 64-bit division each.
/// Exact: with j n = i m + r (0 <= r < m), (j + 1) n = (i + n / m) m + r + n mod m, and
/// r + n mod m < 2 m, so the next index is i + n / m, plus one when r + n mod m >= m.
class EvenSubsample {
 public:
  /// m >= 1; `first`: the first j.
  EvenSubsample(std::size_t n, std::size_t m, std::size_t first = 0) noexcept
      : step_(n / m), rem_(n % m), m_(m), i_(first * n / m), r_(first * n % m) {}

  /// floor(j n / m) for the current j.
  std::size_t index() const noexcept { return i_; }
  /// On to j + 1.
  void next() noexcept {
    i_ += step_;
    r_ += rem_;
    const bool carry = r_ >= m_;
    i_ += carry;
    r_ -= carry ? m_ : 0;
  }

 private:
  std::size_t step_, rem_, m_, i_, r_;
};

}  // namespace sqpose
