// SPDX-License-Identifier: BSD-3-Clause
// Shared by the point-cloud fuzz targets: a bitwise comparison of clouds (NaN equals NaN:
// the writers keep NaN, not its payload).
#pragma once

#include <cmath>
#include <cstring>

#include "fuzz_check.hpp"
#include "scratch.hpp"
#include "sqpose/io/cloud_io.hpp"

namespace sqpose::fuzz {

inline bool same_float(float a, float b) {
  if (std::isnan(a) || std::isnan(b)) return std::isnan(a) && std::isnan(b);
  return std::memcmp(&a, &b, sizeof a) == 0;
}

inline bool same_points(const io::Cloud& a, const io::Cloud& b) {
  if (a.points.size() != b.points.size()) return false;
  for (std::size_t i = 0; i < a.points.size(); ++i) {
    for (int k = 0; k < 3; ++k) {
      if (!same_float(a.points[i][k], b.points[i][k])) return false;
    }
  }
  return true;
}

}  // namespace sqpose::fuzz
