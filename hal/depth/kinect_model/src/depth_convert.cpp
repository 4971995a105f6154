// SPDX-License-Identifier: BSD-3-Clause
#include "sqpose/hal/depth_convert.hpp"

#include "sqpose/core/sensor/kinect_depth.hpp"

#include <cmath>
#include <limits>

namespace sqpose::hal::kinect {

namespace {
float valid_or_nan(double z_m) noexcept {
  if (!(z_m > 0.0) || z_m > kMaxDepthMetres) return std::numeric_limits<float>::quiet_NaN();
  return static_cast<float>(z_m);
}
}  // namespace

DepthCalibration fallback_calibration() noexcept {
  DepthCalibration c;
  c.origin = DepthCalibration::Origin::fallback;
  c.description = "fallback: Magnenat tan fit, Burrus intrinsics (not this unit)";
  c.intrinsics = {594.21f, 591.04f, 339.5f, 242.7f};
  for (std::size_t raw = 0; raw < kRawDepthValues; ++raw)
    c.metres[raw] = ::sqpose::kinect::fallback_depth_m(static_cast<std::uint16_t>(raw));
  c.metres[kRawDepthInvalid] = std::numeric_limits<float>::quiet_NaN();
  return c;
}

Result<DepthCalibration> device_calibration(const ZeroPlane& z) noexcept {
  const bool ok = std::isfinite(z.dcmos_emitter_distance) && z.dcmos_emitter_distance > 0 &&
                  std::isfinite(z.reference_distance) && z.reference_distance > 0 &&
                  std::isfinite(z.reference_pixel_size) && z.reference_pixel_size > 0 &&
                  z.const_shift > 0 && z.const_shift < 512;
  if (!ok) return unexpected(Errc::invalid_argument, "Kinect zero-plane constants implausible");
  DepthCalibration c;
  c.origin = DepthCalibration::Origin::device;
  c.description = "device: zero-plane constants read from this unit";
  const float f = z.reference_distance / (2.0f * z.reference_pixel_size);
  c.intrinsics = {f, f, 320.0f, 240.0f};
  for (std::size_t raw = 0; raw < kRawDepthValues; ++raw) {
    const double x = (static_cast<double>(raw) - 4.0 * z.const_shift) / 4.0 - 0.375;
    const double m = x * z.reference_pixel_size;
    const double denom = z.dcmos_emitter_distance - m;
    const double z_mm =
        denom > 0 ? 10.0 * (m * z.reference_distance / denom + z.reference_distance) : -1.0;
    c.metres[raw] = valid_or_nan(z_mm / 1000.0);
  }
  c.metres[kRawDepthInvalid] = std::numeric_limits<float>::quiet_NaN();
  return c;
}

}  // namespace sqpose::hal::kinect
