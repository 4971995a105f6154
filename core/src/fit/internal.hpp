// SPDX-License-Identifier: BSD-3-Clause
// Internal entry points of the fits (core/src/fit/) for their own tests: not installed, not API.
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

/// The silhouette residuals of the solid sq (in the normalised frame: cloud point = offset
/// + scale * point) against `field`, weight lambda, free space in front with front_margin
/// (< 0: off): returns their 0.5 sum r^2 and, with gradient, its gradient (J^T r).
double silhouette_cost(const Superquadric& sq, const SilhouetteField& field, const Vec3d& offset, double scale,
                       double lambda, double front_margin, FitGradient* gradient);

}  // namespace sqpose::internal
