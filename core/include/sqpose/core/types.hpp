// SPDX-License-Identifier: BSD-3-Clause
// Eigen aliases used across core/, in one place. Points are stored as float (the
// sensor's precision is millimetres); the solvers compute in double.
#pragma once

#include <Eigen/Core>
#include <cmath>
#include <span>

namespace sqpose {

using Vec3f = Eigen::Matrix<float, 3, 1>;
using Vec3d = Eigen::Matrix<double, 3, 1>;
using Mat3d = Eigen::Matrix<double, 3, 3>;

/// A read-only view of points (metres for Kinect data). Non-finite points may appear
/// (organised clouds mark invalid pixels with NaN); every consumer skips them.
using PointSpan = std::span<const Vec3f>;

inline bool is_finite(const Vec3f& p) noexcept {
  // Written out so -funsafe-math-optimizations cannot drop it.
  return std::isfinite(p.x()) && std::isfinite(p.y()) && std::isfinite(p.z());
}

}  // namespace sqpose
