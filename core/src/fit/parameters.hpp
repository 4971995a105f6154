// SPDX-License-Identifier: BSD-3-Clause
// The fits' 11 parameters as the LM vector x: a1 a2 a3 e1 e2 | rotation vector (3) |
// translation (3). Packed from and unpacked into a Superquadric, and unpacked into the
// float form the per-point kernels read (KernelParams).
#pragma once

#include <Eigen/Geometry>
#include <cmath>
#include <limits>

#include "sqpose/core/superquadric/superquadric.hpp"
#include "sqpose/core/types.hpp"

namespace sqpose::fit {

constexpr int kParams = 11;
using Vector = Eigen::Matrix<double, kParams, 1>;
using Matrix = Eigen::Matrix<double, kParams, kParams>;
// Parameter layout: a1 a2 a3 e1 e2 | rotation vector (3) | translation (3).
constexpr int kA = 0, kE1 = 3, kE2 = 4, kRot = 5, kT = 8;

constexpr double kInf = std::numeric_limits<double>::infinity();

/// Parameters unpacked for the kernel.
struct KernelParams {
  float inv_a[3];
  float e1, e2;
  float R[9];   // row-major R
  float t[3];
  float vol;    // sqrt(a1 a2 a3), or 1 for the plain algebraic error; radial: abar^k
  float dlv;    // radial: d log vol / d a_i = k / (3 abar), the same for every i (0: no factor)
};

inline Mat3d rotation_of(const Vector& x) {
  const Vec3d w = x.segment<3>(kRot);
  const double angle = w.norm();
  if (angle < 1e-12) return Mat3d::Identity();
  return Eigen::AngleAxisd(angle, w / angle).toRotationMatrix();
}

inline Vec3d rotation_vector(const Mat3d& R) {
  const Eigen::AngleAxisd aa(R);
  return aa.axis() * aa.angle();
}

inline Vector pack(const Superquadric& sq) {
  Vector x;
  x.segment<3>(kA) = sq.a;
  x[kE1] = sq.e1;
  x[kE2] = sq.e2;
  x.segment<3>(kRot) = rotation_vector(sq.R);
  x.segment<3>(kT) = sq.t;
  return x;
}

inline Superquadric unpack_superquadric(const Vector& x) {
  Superquadric sq;
  sq.a = x.segment<3>(kA);
  sq.e1 = x[kE1];
  sq.e2 = x[kE2];
  sq.R = rotation_of(x);
  sq.t = x.segment<3>(kT);
  return sq;
}

inline KernelParams unpack(const Vector& x, bool volume_factor) {
  KernelParams k{};
  for (int i = 0; i < 3; ++i) k.inv_a[i] = static_cast<float>(1.0 / x[kA + i]);
  k.e1 = static_cast<float>(x[kE1]);
  k.e2 = static_cast<float>(x[kE2]);
  const Mat3d R = rotation_of(x);
  for (int r = 0; r < 3; ++r)
    for (int c = 0; c < 3; ++c) k.R[3 * r + c] = static_cast<float>(R(r, c));
  for (int i = 0; i < 3; ++i) k.t[i] = static_cast<float>(x[kT + i]);
  k.vol = volume_factor ? static_cast<float>(std::sqrt(x[kA] * x[kA + 1] * x[kA + 2])) : 1.0f;
  return k;
}

/// abar = (a1 + a2 + a3) / 3: the size the residuals' scales and the priors' weights use.
inline double mean_semi_axis(const Vector& x) { return (x[kA] + x[kA + 1] + x[kA + 2]) / 3.0; }

/// The sized radial residual's factor abar^k, abar the mean semi-axis (1 when k is 0),
/// and its d log / d a_i = k / (3 abar). The mean, not the product a1 a2 a3 that Solina's
/// factor uses: with the product, collapsing one axis shrinks every residual, and fits
/// pulled by the support plane fall into such needles and sheets.
inline double size_factor(const Vector& x, double k, double* dlog = nullptr) {
  if (k == 0.0) {
    if (dlog) *dlog = 0.0;
    return 1.0;
  }
  const double abar = mean_semi_axis(x);
  if (dlog) *dlog = k / (3.0 * abar);
  return std::pow(abar, k);
}

/// As unpack(), for the radial kernel with the size factor abar^k (k 0: none).
inline KernelParams unpack_radial(const Vector& x, double k_size) {
  KernelParams k = unpack(x, false);
  double dlog = 0.0;
  k.vol = static_cast<float>(size_factor(x, k_size, &dlog));
  k.dlv = static_cast<float>(dlog);
  return k;
}

}  // namespace sqpose::fit
