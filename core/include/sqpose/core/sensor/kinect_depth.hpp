// SPDX-License-Identifier: BSD-3-Clause
// The Kinect v1's depth model when no unit's calibration is known: raw 11-bit disparity
// to metres by Stéphane Magnenat's fit (openkinect.org, "Imaging Information"),
//   z = 0.1236 tan(raw / 2842.5 + 1.1863) m,
// a few cm within 2.5 m (closer than the first-order 1/x fit). The one model of the
// product: the HAL's fallback depth table is built from it (hal/depth/kinect_model,
// depth_convert.hpp; a unit's own zero-plane constants replace it there when they can be
// read), and the scene converts raw Kinect frames read from files with it.
#pragma once

#include <array>
#include <cmath>
#include <cstddef>
#include <cstdint>
#include <limits>

namespace sqpose::kinect {

/// The raw value of a pixel with no measurement.
inline constexpr std::uint16_t kRawDepthInvalid = 2047;
/// Raw values of the 11-bit disparity (0 .. 2047).
inline constexpr std::size_t kRawDepthValues = 2048;
/// Depths beyond this are no reading (the sensor's range ends well before it).
inline constexpr float kMaxDepthMetres = 10.0f;

/// Metres for a raw disparity by the fit above; NaN for no depth: 2047, raw values whose
/// angle passes pi/2 (raw >= 1093) and depths beyond kMaxDepthMetres.
inline float fallback_depth_m(std::uint16_t raw) noexcept {
  constexpr float kNaN = std::numeric_limits<float>::quiet_NaN();
  if (raw >= kRawDepthInvalid) return kNaN;
  const double angle = static_cast<double>(raw) / 2842.5 + 1.1863;
  // Past pi/2 the tangent turns negative: no depth there.
  const double z = angle < 1.5707963267948966 ? 0.1236 * std::tan(angle) : -1.0;
  if (!(z > 0.0) || z > kMaxDepthMetres) return kNaN;
  return static_cast<float>(z);
}

/// fallback_depth_m of every raw value, built once on first use (static storage, no heap;
/// thread-safe initialisation), for converting whole frames.
inline const std::array<float, kRawDepthValues>& fallback_depth_table() noexcept {
  static const std::array<float, kRawDepthValues> table = [] {
    std::array<float, kRawDepthValues> t{};
    for (std::size_t raw = 0; raw < kRawDepthValues; ++raw) t[raw] = fallback_depth_m(static_cast<std::uint16_t>(raw));
    return t;
  }();
  return table;
}

}  // namespace sqpose::kinect
