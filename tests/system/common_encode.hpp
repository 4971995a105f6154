// SPDX-License-Identifier: BSD-3-Clause
// Metric depth -> raw 11-bit Kinect disparity through a calibration table (the nearest raw
// value of the table's monotone part; 0 or out of range -> 2047), as the simulated board
// encodes its rendered scene. Shared by the host-side scene writer (fallback table, for
// the replay recording) and the guest's emulated Kinect (its own zero-plane table, which
// the driver reads back over GM/RB).
#pragma once

#include <algorithm>
#include <cmath>
#include <cstdint>
#include <utility>
#include <vector>

#include "sqpose/hal/depth_source.hpp"

namespace sqpose::systest {

inline std::vector<std::uint16_t> encode_depth(const std::vector<float>& metres, const hal::DepthCalibration& cal) {
  std::vector<std::pair<float, std::uint16_t>> inv;
  for (std::uint16_t r = 0; r < hal::kRawDepthInvalid; ++r) {
    const float m = cal.metres[r];
    if (!std::isfinite(m)) continue;
    if (!inv.empty() && m <= inv.back().first) break;
    inv.emplace_back(m, r);
  }
  std::vector<std::uint16_t> raw(metres.size(), hal::kRawDepthInvalid);
  for (std::size_t i = 0; i < metres.size(); ++i) {
    const float z = metres[i];
    if (!(z > 0.0f) || inv.empty()) continue;
    auto it = std::lower_bound(inv.begin(), inv.end(), z, [](const auto& p, float v) { return p.first < v; });
    if (it == inv.end()) continue;
    if (it != inv.begin() && z - (it - 1)->first < it->first - z) --it;
    raw[i] = it->second;
  }
  return raw;
}

}  // namespace sqpose::systest
