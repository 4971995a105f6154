// SPDX-License-Identifier: BSD-3-Clause
// The LM problem of the fits (levenberg_marquardt.hpp's Problem): the points' residuals
// through the kernels, the support-plane residual and the silhouette residuals.
#pragma once

#include <Eigen/Geometry>
#include <cmath>

#include "kernels.hpp"
#include "parameters.hpp"
#include "silhouette_term.hpp"
#include "sqpose/core/fit/support_plane.hpp"

namespace sqpose::fit {

/// The support-plane prior in normalised units: the residual lambda * support_gap.
struct PlaneTerm {
  SupportPlane plane;
  double lambda = 0.0;
  /// Cauchy's scale squared on lambda * gap (0: least squares).
  double c2 = 0.0;
};

/// The LM problem: Solina's algebraic residuals or the radial ones over a point set under
/// a Loss, with box bounds, and optionally the support-plane and the silhouette residuals.
class SolinaProblem {
 public:
  static constexpr int kParams = fit::kParams;
  using Vector = fit::Vector;
  using Matrix = fit::Matrix;

  SolinaProblem(const PointSet& set, const Vector& lower, const Vector& upper, const Loss& loss,
                const PlaneTerm* plane = nullptr, bool radial = false, double size_k = 0.0,
                const SilhouetteTerm* silhouette = nullptr)
      : set_(set), lower_(lower), upper_(upper), loss_(loss), plane_(plane), radial_(radial), size_k_(size_k),
        silhouette_(silhouette) {}

  bool linearize(const Vector& x, Matrix& jtj, Vector& jtr, double& cost) const {
    double acc[12][12];
    cost = radial_ ? normal_equations_radial(unpack_radial(x, size_k_), set_, loss_, acc)
                   : normal_equations(unpack(x, true), set_, loss_, acc);
    for (int r = 0; r < kParams; ++r) {
      for (int c = r; c < kParams; ++c) jtj(r, c) = jtj(c, r) = acc[r][c];
      jtr[r] = acc[r][11];
    }
    if (plane_ != nullptr) {  // one more residual: lambda * gap
      FitGradient g;
      const double gap = support_gap(unpack_superquadric(x), plane_->plane, g);
      double l2 = plane_->lambda * plane_->lambda;
      const double r2 = l2 * gap * gap;
      if (plane_->c2 > 0.0) {  // IRLS as the points: weight 1 / (1 + r^2 / c^2)
        cost += 0.5 * plane_->c2 * std::log1p(r2 / plane_->c2);
        l2 /= 1.0 + r2 / plane_->c2;
      } else {
        cost += 0.5 * r2;
      }
      jtj.noalias() += l2 * g * g.transpose();
      jtr += (l2 * gap) * g;
    }
    if (silhouette_ != nullptr) silhouette_accumulate(x, *silhouette_, jtj, jtr, cost);
    return std::isfinite(cost) && jtj.allFinite() && jtr.allFinite();
  }

  Vector plus(const Vector& x, const Vector& dx) const {
    Vector y = x + dx;
    const Mat3d R = rotation_of(x) * Eigen::AngleAxisd(dx.segment<3>(kRot).norm(),
                                                       dx.segment<3>(kRot).norm() > 0
                                                           ? Vec3d(dx.segment<3>(kRot).normalized())
                                                           : Vec3d::UnitX()).toRotationMatrix();
    y.segment<3>(kRot) = rotation_vector(R);
    return y.cwiseMax(lower_).cwiseMin(upper_);
  }

  const Vector& lower() const { return lower_; }
  const Vector& upper() const { return upper_; }

 private:
  PointSet set_;
  Vector lower_, upper_;
  Loss loss_;
  const PlaneTerm* plane_;
  bool radial_;
  double size_k_;
  const SilhouetteTerm* silhouette_;
};

}  // namespace sqpose::fit
