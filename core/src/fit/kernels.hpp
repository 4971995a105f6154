// SPDX-License-Identifier: BSD-3-Clause
// The per-point passes of the fits (kernels.cpp): Solina's algebraic residual and the
// radial one with their analytic Jacobians, the loss, the normal equations and the cost
// over a point set. They run in float over structure-of-arrays blocks of kBlock points so
// that g++ vectorises them (see core/math/fast_math.hpp); sums are accumulated in double.
// Each entry point is compiled twice on x86-64 (sqpose/core/detail/kernel_clones.hpp).
#pragma once

#include <cstddef>

#include "parameters.hpp"
#include "sqpose/core/fit/superquadric_fit.hpp"

namespace sqpose::fit {

constexpr int kBlock = 128;  // points per kernel block

/// The points a pass runs over: (x[i], y[i], z[i]) for i in [0, n), optionally weighted.
struct PointSet {
  const float* x;
  const float* y;
  const float* z;
  std::size_t n;
  const float* w = nullptr;  ///< per-point weights (voxel point counts), or none (all 1)
};

/// The points p[0, p.n) with weights w (or none) as a PointSet.
template <std::size_t kCapacity>
PointSet point_set(const PointArrays<kCapacity>& p, const float* w = nullptr) {
  return PointSet{p.x, p.y, p.z, p.n, w};
}

/// The loss on a residual r, fixed for one solve: least squares rho(r) = r^2; Cauchy's
/// c^2 log(1 + r^2/c^2) (c2 > 0); or the negative log-likelihood of a Gaussian-uniform
/// mixture (two_s2 = 2 sigma^2 > 0, kappa = the uniform part's density relative to the
/// Gaussian's peak), scaled to equal r^2 near 0: rho(r) = 2 sigma^2 (log(1 + kappa) -
/// log(e^(-r^2 / 2 sigma^2) + kappa)). Its rho' = d rho / d(r^2) is the posterior
/// probability that the point is an inlier: Gauss-Newton on it is EM's M-step.
struct Loss {
  float c2 = 0.0f;
  float two_s2 = 0.0f;
  float kappa = 0.0f;
};

/// 0.5 sum w rho(r) over the set is returned; acc gets [J r]^T [J r] (12 x 12, upper
/// triangle) of the algebraic residuals r = k.vol (F^e1 - 1), their rows scaled by
/// sqrt(w rho'): the Gauss-Newton normal equations.
double normal_equations(const KernelParams& k, const PointSet& set, const Loss& loss, double (&acc)[12][12]);

/// As normal_equations(), for the radial residual (unpack_radial()).
double normal_equations_radial(const KernelParams& k, const PointSet& set, const Loss& loss,
                               double (&acc)[12][12]);

/// sum w rho(r) over the set (cost-only pass) of the algebraic residual.
double loss_sum(const KernelParams& k, const PointSet& s, const Loss& loss);

/// As loss_sum(), for the radial residual.
double loss_sum_radial(const KernelParams& k, const PointSet& s, const Loss& loss);

/// The mixture's E-step statistics over the set: sum w p r^2 and sum w p, p the posterior
/// inlier probability under `loss` (a mixture loss), for sigma^2 = their ratio.
void radial_posterior_moments(const KernelParams& k, const PointSet& s, const Loss& loss, double& wpr2,
                              double& wp);

}  // namespace sqpose::fit
