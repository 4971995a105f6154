// SPDX-License-Identifier: BSD-3-Clause
// Internal entry points of superquadric_fit.cpp for its own tests: not installed, not API.
#pragma once

#include "sqpose/core/fit/superquadric_fit.hpp"
#include "sqpose/core/fit/support_plane.hpp"

namespace sqpose::internal {

/// The residual of one point p (the kernels' float arithmetic, any frame) that the fits
/// minimise for `residual` (algebraic: Solina's sqrt(a1 a2 a3) (F^e1 - 1); radial: |q| -
/// rho; sized_radial: the radial one times the size factor of `size_exponent`) and, with J,
/// its derivatives as the solver sees them (FitGradient's tangent space).
double point_residual(const Superquadric& sq, Residual residual, double size_exponent, const Vec3f& p,
                      FitGradient* J);

}  // namespace sqpose::internal
