// SPDX-License-Identifier: BSD-3-Clause
// Forward-mode automatic differentiation with a fixed number of partials (dual numbers,
// as Ceres' Jet): Dual<N> carries a value and its gradient with respect to N inputs.
// For the few scalar functions whose derivatives are tedious by hand (the superquadric's
// support function in the plane prior); the per-point kernels stay analytic.
// Header-only, fixed-size, no allocation.
#pragma once

#include <cmath>

#include <Eigen/Core>

namespace sqpose {

template <int N>
struct Dual {
  using Gradient = Eigen::Matrix<double, N, 1>;
  double v = 0.0;
  Gradient g = Gradient::Zero();

  Dual() = default;
  Dual(double value) : v(value) {}  // NOLINT: constants convert implicitly
  Dual(double value, const Gradient& grad) : v(value), g(grad) {}
  /// The i-th input with value `value`: d/d input_i = 1.
  static Dual variable(double value, int i) {
    Dual d(value);
    d.g[i] = 1.0;
    return d;
  }
};

template <int N> Dual<N> operator+(const Dual<N>& a, const Dual<N>& b) { return {a.v + b.v, a.g + b.g}; }
template <int N> Dual<N> operator-(const Dual<N>& a, const Dual<N>& b) { return {a.v - b.v, a.g - b.g}; }
template <int N> Dual<N> operator-(const Dual<N>& a) { return {-a.v, -a.g}; }
template <int N> Dual<N> operator*(const Dual<N>& a, const Dual<N>& b) {
  return {a.v * b.v, a.g * b.v + b.g * a.v};
}
template <int N> Dual<N> operator/(const Dual<N>& a, const Dual<N>& b) {
  const double inv = 1.0 / b.v;
  return {a.v * inv, (a.g - b.g * (a.v * inv)) * inv};
}
template <int N> Dual<N> operator+(const Dual<N>& a, double b) { return {a.v + b, a.g}; }
template <int N> Dual<N> operator+(double a, const Dual<N>& b) { return {a + b.v, b.g}; }
template <int N> Dual<N> operator-(const Dual<N>& a, double b) { return {a.v - b, a.g}; }
template <int N> Dual<N> operator-(double a, const Dual<N>& b) { return {a - b.v, -b.g}; }
template <int N> Dual<N> operator*(const Dual<N>& a, double b) { return {a.v * b, a.g * b}; }
template <int N> Dual<N> operator*(double a, const Dual<N>& b) { return {a * b.v, b.g * a}; }
template <int N> Dual<N> operator/(const Dual<N>& a, double b) { return {a.v / b, a.g / b}; }
template <int N> Dual<N> operator/(double a, const Dual<N>& b) {
  return {a / b.v, b.g * (-a / (b.v * b.v))};
}

template <int N> Dual<N> exp(const Dual<N>& a) {
  const double e = std::exp(a.v);
  return {e, a.g * e};
}
template <int N> Dual<N> log(const Dual<N>& a) { return {std::log(a.v), a.g / a.v}; }
template <int N> Dual<N> abs(const Dual<N>& a) { return a.v < 0.0 ? -a : a; }
/// max(a, b) for a constant floor b (the derivative is 0 where the floor holds).
template <int N> Dual<N> max(const Dual<N>& a, double b) { return a.v >= b ? a : Dual<N>(b); }
/// a^b for a > 0.
template <int N> Dual<N> pow(const Dual<N>& a, const Dual<N>& b) { return exp(b * log(a)); }

inline double value_of(double x) { return x; }
template <int N> double value_of(const Dual<N>& x) { return x.v; }

}  // namespace sqpose
