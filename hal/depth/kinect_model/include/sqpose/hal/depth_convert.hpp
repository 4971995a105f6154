// SPDX-License-Identifier: BSD-3-Clause
// Kinect v1 raw disparity -> metres, as a 2048-entry table built once per device.
//
// Device calibration (preferred): the unit's zero-plane constants and const_shift, read
// over USB at open, through the reference-plane model libfreenect uses
// (src/registration.c, freenect_raw_to_mm), written here from its description:
//   x = (raw - 4 const_shift) / 4 - 0.375,  m = x * reference_pixel_size,
//   z_mm = 10 (m * reference_distance / (dcmos_emitter_distance - m) + reference_distance)
// and f = reference_distance / (2 reference_pixel_size) px, centre (320, 240).
//
// Fallback (when the constants cannot be read, e.g. a recording without device.json):
//   z_m = 0.1236 tan(raw / 2842.5 + 1.1863)   (Stéphane Magnenat's fit, openkinect.org
//   "Imaging Information"; a few cm within 2.5 m, better than the first-order 1/x fit;
//   core's sensor/kinect_depth.hpp, the model the scene uses for raw frames too),
// and the Burrus intrinsics used by libfreenect's examples (fx 594.21, fy 591.04,
// cx 339.5, cy 242.7). These are another unit's numbers: sizes can be off by ~3 %.
// Both: raw 2047, and any depth that is not in (0, 10] m, map to NaN (no depth).
#pragma once

#include "sqpose/core/sensor/kinect_depth.hpp"
#include "sqpose/hal/depth_source.hpp"
#include "sqpose/hal/kinect_protocol.hpp"

namespace sqpose::hal::kinect {

inline constexpr float kMaxDepthMetres = ::sqpose::kinect::kMaxDepthMetres;

/// The fallback table and intrinsics (Origin::fallback).
DepthCalibration fallback_calibration() noexcept;

/// The table and intrinsics of one unit (Origin::device).
/// \return Errc::invalid_argument if the constants are not finite and positive
///         (a garbled reply must not become a plausible-looking but wrong table).
Result<DepthCalibration> device_calibration(const ZeroPlane& z) noexcept;

}  // namespace sqpose::hal::kinect
