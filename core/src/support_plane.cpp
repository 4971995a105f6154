// SPDX-License-Identifier: BSD-3-Clause
#include "sqpose/core/fit/support_plane.hpp"

#include <Eigen/Geometry>
#include <cmath>

#include "sqpose/core/math/dual.hpp"

namespace sqpose {

double support_gap(const Superquadric& sq, const SupportPlane& plane) {
  const Vec3d u = sq.R.transpose() * plane.normal;
  return plane.height(sq.t) - support_local(sq.a.x(), sq.a.y(), sq.a.z(), sq.e1, sq.e2, u.x(), u.y(), u.z());
}

double support_gap(const Superquadric& sq, const SupportPlane& plane, FitGradient& gradient) {
  using D = Dual<8>;  // inputs: a1 a2 a3 e1 e2 u1 u2 u3
  const Vec3d u = sq.R.transpose() * plane.normal;
  const D h = support_local(D::variable(sq.a.x(), 0), D::variable(sq.a.y(), 1), D::variable(sq.a.z(), 2),
                            D::variable(sq.e1, 3), D::variable(sq.e2, 4), D::variable(u.x(), 5),
                            D::variable(u.y(), 6), D::variable(u.z(), 7));
  // R <- R Exp(w) turns u = R^T n into Exp(-w) u ~ u + u x w, so dh/dw = (dh/du) x u.
  const Vec3d dh_du = h.g.segment<3>(5);
  gradient.segment<5>(0) = -h.g.segment<5>(0);
  gradient.segment<3>(5) = -dh_du.cross(u);
  gradient.segment<3>(8) = plane.normal;
  return plane.height(sq.t) - h.v;
}

double lift_onto(Superquadric& sq, const SupportPlane& plane) {
  const double gap = support_gap(sq, plane);
  if (!(gap < 0.0)) return 0.0;
  sq.t -= gap * plane.normal;
  return -gap;
}

double rest_on(Superquadric& sq, const SupportPlane& plane, double max_gap, double min_cos) {
  const double gap = support_gap(sq, plane);
  // Resting already: within rounding of the plane (a solid lift_onto just moved there).
  const double touching = 1e-6 * sq.a.maxCoeff();
  if (!(std::abs(gap) > touching && gap < max_gap)) return 0.0;
  const Vec3d c = sq.R.transpose() * plane.normal;  // the normal in the solid's frame
  int k = 0;
  for (int j = 1; j < 3; ++j)
    if (std::abs(c[j]) > std::abs(c[k])) k = j;
  const double cos_k = std::abs(c[k]);
  if (!(cos_k >= min_cos) || !(cos_k > 0.0)) return 0.0;
  const double grow = 0.5 * gap / cos_k;  // < 0: shrink
  if (!(sq.a[k] + grow >= 0.5 * sq.a[k])) return 0.0;
  sq.a[k] += grow;
  sq.t -= 0.5 * gap * plane.normal;
  sq.t -= support_gap(sq, plane) * plane.normal;  // exactly onto it
  return std::abs(gap);
}

}  // namespace sqpose
