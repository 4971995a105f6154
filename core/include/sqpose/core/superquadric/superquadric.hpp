// SPDX-License-Identifier: BSD-3-Clause
// The superquadric model: 11 parameters {a1, a2, a3, e1, e2, rotation (3), translation (3)}
// and the functions of it that everything else uses. Scalar reference code (std::pow):
// the fits use their own vectorisable kernels and are tested against these.
//
// Conventions (Barr 1981; Jaklic, Leonardis, Solina 2000, "Segmentation and Recovery of
// Superquadrics", ch. 2):
//   in the superquadric's own frame, with x' = |x|/a1 etc.,
//     F(x, y, z) = ( x'^(2/e2) + y'^(2/e2) )^(e2/e1) + z'^(2/e1)
//   F < 1 inside, F = 1 on the surface, F > 1 outside. e1 shapes the z (north-south)
//   profile, e2 the xy (east-west) cross-section: e -> 0 square, e = 1 round.
//   `R`'s columns are the superquadric's x, y, z axes in the cloud frame; a point q of the
//   superquadric frame lies at p = R q + t (so this is camera_T_object).
#pragma once

#include <cmath>
#include <numbers>
#include <span>

#include <Eigen/Core>

#include "sqpose/core/types.hpp"

namespace sqpose {

/// The support function of a superquadric in its own frame: the largest u . q over the
/// solid, for a direction u (unit or not). F <= 1 is the unit ball of the nested norm
/// ||( ||(x/a1, y/a2)||_(2/e2), z/a3 )||_(2/e1), so h is the dual nested norm:
///   h(u) = ||( ||(a1 u1, a2 u2)||_p, a3 u3 )||_q,  p = 2/(2 - e2), q = 2/(2 - e1).
/// Exact for convex shapes (e1, e2 <= 1, the fits' default bounds); for 1 < e < 2 it is
/// the support of a slightly larger convex solid. T is double or Dual<N> (derivatives).
template <typename T>
T support_local(const T& a1, const T& a2, const T& a3, const T& e1, const T& e2, const T& u1,
                const T& u2, const T& u3) {
  using std::abs;
  using std::exp;
  using std::log;
  using std::max;
  constexpr double kFloor = 1e-150;  // a component this small contributes nothing
  const T p = 2.0 / (2.0 - e2), q = 2.0 / (2.0 - e1);
  const T l1 = log(max(abs(a1 * u1), kFloor)), l2 = log(max(abs(a2 * u2), kFloor));
  const T l3 = log(max(abs(a3 * u3), kFloor));
  const T lr = log(max(exp(p * l1) + exp(p * l2), kFloor)) / p;  // log ||(a1 u1, a2 u2)||_p
  return exp(log(max(exp(q * lr) + exp(q * l3), kFloor)) / q);
}

struct Superquadric {
  Vec3d a{1.0, 1.0, 1.0};        ///< semi-axes a1, a2, a3 (cloud units, > 0)
  double e1 = 1.0;               ///< north-south (z) exponent, > 0
  double e2 = 1.0;               ///< east-west (xy) exponent, > 0
  Mat3d R = Mat3d::Identity();   ///< columns: the superquadric's axes in the cloud frame
  Vec3d t = Vec3d::Zero();       ///< centre in the cloud frame

  /// The point p of the cloud frame in the superquadric's frame: R^T (p - t).
  Vec3d to_local(const Vec3d& p) const { return R.transpose() * (p - t); }
  Vec3d to_world(const Vec3d& q) const { return R * q + t; }

  /// The inside-outside function F of a point given in the superquadric's own frame.
  double inside_outside_local(const Vec3d& q) const {
    const double x = std::abs(q.x()) / a.x(), y = std::abs(q.y()) / a.y(),
                 z = std::abs(q.z()) / a.z();
    const double xy = std::pow(x, 2.0 / e2) + std::pow(y, 2.0 / e2);
    return std::pow(xy, e2 / e1) + std::pow(z, 2.0 / e1);
  }
  /// F of a point given in the cloud frame.
  double inside_outside(const Vec3d& p) const { return inside_outside_local(to_local(p)); }
  bool contains(const Vec3d& p) const { return inside_outside(p) <= 1.0; }

  /// Radial distance from p to the surface along the ray from the centre through p:
  /// |q| * |1 - F(q)^(-e1/2)| (Whaite & Ferrie 1991; the EMS residual). 0 on the surface.
  double radial_distance(const Vec3d& p) const {
    const Vec3d q = to_local(p);
    const double n = q.norm();
    if (n == 0.0) return a.minCoeff();  // the centre: distance to the nearest surface point
    return n * std::abs(1.0 - std::pow(inside_outside_local(q), -e1 / 2.0));
  }

  /// The support function in the cloud frame: max over the solid of dir . p (for a unit
  /// dir, the signed distance of the farthest supporting plane). See support_local.
  double support(const Vec3d& dir) const {
    const Vec3d u = R.transpose() * dir;
    return dir.dot(t) + support_local(a.x(), a.y(), a.z(), e1, e2, u.x(), u.y(), u.z());
  }

  /// Volume: 2 a1 a2 a3 e1 e2 B(e1/2 + 1, e1) B(e2/2, e2/2) (Jaklic et al., eq. 2.60).
  double volume() const {
    auto beta = [](double x, double y) {
      return std::exp(std::lgamma(x) + std::lgamma(y) - std::lgamma(x + y));
    };
    return 2.0 * a.x() * a.y() * a.z() * e1 * e2 * beta(e1 / 2.0 + 1.0, e1) *
           beta(e2 / 2.0, e2 / 2.0);
  }

  /// The surface point at latitude eta in [-pi/2, pi/2] and longitude omega in [-pi, pi)
  /// (the explicit form with signed powers), in the cloud frame.
  Vec3d surface_point(double eta, double omega) const {
    auto spow = [](double v, double e) { return std::copysign(std::pow(std::abs(v), e), v); };
    const double ce = spow(std::cos(eta), e1), se = spow(std::sin(eta), e1);
    const Vec3d q(a.x() * ce * spow(std::cos(omega), e2), a.y() * ce * spow(std::sin(omega), e2),
                  a.z() * se);
    return to_world(q);
  }

  /// Fills `out` with surface points on an n_eta x n_omega grid of angles (n_eta *
  /// n_omega must equal out.size()). Allocation: none.
  void sample_surface(std::span<Vec3f> out, int n_eta, int n_omega) const {
    std::size_t k = 0;
    for (int i = 0; i < n_eta; ++i) {
      const double eta = -std::numbers::pi / 2 + std::numbers::pi * (i + 0.5) / n_eta;
      for (int j = 0; j < n_omega && k < out.size(); ++j) {
        const double omega = -std::numbers::pi + 2.0 * std::numbers::pi * j / n_omega;
        out[k++] = surface_point(eta, omega).cast<float>();
      }
    }
  }
};

}  // namespace sqpose
