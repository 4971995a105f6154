// SPDX-License-Identifier: BSD-3-Clause
// The solver on problems with known answers: linear least squares (one step), a curve
// fit with noise-free data (exact recovery), Rosenbrock, and bounds that bind.
#include "sqpose/core/lm/levenberg_marquardt.hpp"

#include <gtest/gtest.h>

#include <Eigen/LU>

#include <Eigen/Cholesky>

#include <cmath>
#include <cstdlib>
#include <limits>

namespace sqpose::lm {
namespace {

constexpr double kInf = std::numeric_limits<double>::infinity();

// r_i = y_i - a exp(b t_i), i = 0..19.
struct ExpCurve {
  static constexpr int kParams = 2;
  using Vector = Eigen::Matrix<double, 2, 1>;
  using Matrix = Eigen::Matrix<double, 2, 2>;
  Vector lo{-kInf, -kInf}, hi{kInf, kInf};
  double a_true = 2.5, b_true = -0.7;
  double y(int i) const { return a_true * std::exp(b_true * 0.1 * i); }
  bool linearize(const Vector& x, Matrix& jtj, Vector& jtr, double& cost) const {
    jtj.setZero();
    jtr.setZero();
    cost = 0;
    for (int i = 0; i < 20; ++i) {
      const double t = 0.1 * i, e = std::exp(x[1] * t);
      const double r = x[0] * e - y(i);
      const Vector J(e, x[0] * t * e);
      jtj += J * J.transpose();
      jtr += J * r;
      cost += 0.5 * r * r;
    }
    return true;
  }
  Vector plus(const Vector& x, const Vector& dx) const { return (x + dx).cwiseMax(lo).cwiseMin(hi); }
  const Vector& lower() const { return lo; }
  const Vector& upper() const { return hi; }
};

// Rosenbrock as residuals: r = (10 (y - x^2), 1 - x).
struct Rosenbrock {
  static constexpr int kParams = 2;
  using Vector = Eigen::Matrix<double, 2, 1>;
  using Matrix = Eigen::Matrix<double, 2, 2>;
  Vector lo{-kInf, -kInf}, hi{kInf, kInf};
  bool linearize(const Vector& x, Matrix& jtj, Vector& jtr, double& cost) const {
    Eigen::Matrix<double, 2, 1> r(10 * (x[1] - x[0] * x[0]), 1 - x[0]);
    Matrix J;
    J << -20 * x[0], 10, -1, 0;
    jtj = J.transpose() * J;
    jtr = J.transpose() * r;
    cost = 0.5 * r.squaredNorm();
    return true;
  }
  Vector plus(const Vector& x, const Vector& dx) const { return (x + dx).cwiseMax(lo).cwiseMin(hi); }
  const Vector& lower() const { return lo; }
  const Vector& upper() const { return hi; }
};

TEST(LevenbergMarquardt, RecoversAnExponentialCurveExactly) {
  ExpCurve p;
  ExpCurve::Vector x(1.0, 0.0);
  const Summary s = solve(p, x, Options{});
  EXPECT_TRUE(converged(s.termination)) << to_string(s.termination);
  EXPECT_NEAR(x[0], 2.5, 1e-6);
  EXPECT_NEAR(x[1], -0.7, 1e-6);
  EXPECT_LT(s.final_cost, 1e-12);
  EXPECT_LE(s.final_cost, s.initial_cost);
}

TEST(LevenbergMarquardt, SolvesRosenbrockFromTheClassicStart) {
  Rosenbrock p;
  Rosenbrock::Vector x(-1.2, 1.0);
  Options o;
  o.max_iterations = 200;
  const Summary s = solve(p, x, o);
  EXPECT_TRUE(converged(s.termination)) << to_string(s.termination);
  EXPECT_NEAR(x[0], 1.0, 1e-5);
  EXPECT_NEAR(x[1], 1.0, 1e-5);
}

TEST(LevenbergMarquardt, StopsAtABindingBoundWithTheOtherParameterOptimal) {
  // Bound a <= 2: the constrained optimum has a = 2 and b the best b for a = 2.
  ExpCurve p;
  p.hi = ExpCurve::Vector(2.0, kInf);
  ExpCurve::Vector x(1.0, 0.0);
  Options o;
  o.cost_tolerance = 1e-15;  // converge tightly: the test checks optimality
  o.step_tolerance = 1e-14;
  const Summary s = solve(p, x, o);
  EXPECT_TRUE(converged(s.termination)) << to_string(s.termination);
  EXPECT_DOUBLE_EQ(x[0], 2.0);
  // Optimal b for fixed a = 2: the 1-D derivative of the cost vanishes.
  ExpCurve::Matrix jtj;
  ExpCurve::Vector g;
  double c;
  p.linearize(x, jtj, g, c);
  EXPECT_NEAR(g[1], 0.0, 1e-6);
  EXPECT_LT(g[0], 0.0);  // the cost still wants a larger a: the bound binds
}

TEST(LevenbergMarquardt, IterationCapIsHonouredAndReported) {
  Rosenbrock p;
  Rosenbrock::Vector x(-1.2, 1.0);
  Options o;
  o.max_iterations = 3;
  const Summary s = solve(p, x, o);
  EXPECT_EQ(s.termination, Termination::max_iterations);
  EXPECT_EQ(s.iterations, 3);
}

TEST(LevenbergMarquardt, DeadlineStopsTheSolve) {
  Rosenbrock p;
  Rosenbrock::Vector x(-1.2, 1.0);
  Options o;
  o.deadline = Deadline{[](const void*) { return true; }, nullptr};
  const Summary s = solve(p, x, o);
  EXPECT_EQ(s.termination, Termination::deadline);
  EXPECT_EQ(s.iterations, 0);
}

TEST(LevenbergMarquardt, NonFiniteStartIsReportedNotIterated) {
  Rosenbrock p;
  Rosenbrock::Vector x(std::nan(""), 1.0);
  const Summary s = solve(p, x, Options{});
  EXPECT_EQ(s.termination, Termination::evaluation_failed);
}

// The solver's checked Cholesky solve against an independent solver (Eigen's full-pivot LU,
// not the LLT the solve wraps, on the unscaled system) on damped normal equations like the
// fits' (11 parameters, scales from 1e-6 to 1e3), and its refusals.
TEST(LevenbergMarquardt, CholeskySolveMatchesEigenOnSpdSystems) {
  using M = Eigen::Matrix<double, 11, 11>;
  using V = Eigen::Matrix<double, 11, 1>;
  std::srand(7);
  for (int trial = 0; trial < 50; ++trial) {
    const Eigen::Matrix<double, 20, 11> j = Eigen::Matrix<double, 20, 11>::Random();
    V scale;
    for (int i = 0; i < 11; ++i) scale[i] = std::pow(10.0, -6.0 + 9.0 * i / 10.0);
    M a = scale.asDiagonal() * (j.transpose() * j) * scale.asDiagonal();
    a.diagonal() *= 1.0 + 1e-4;  // Marquardt damping
    const V b = V::Random();
    V x = V::Constant(42.0);
    ASSERT_TRUE(cholesky_solve<11>(a, b, x)) << "trial " << trial;
    // a = D m D with m = damped J^T J, well conditioned: D x solves m (D x) = D^-1 b, which
    // LU on m gives without the scales (a itself is too ill-conditioned, ~1e18, for two
    // algorithms to agree on x directly).
    M m = j.transpose() * j;
    m.diagonal() *= 1.0 + 1e-4;
    const V ref = m.fullPivLu().solve(scale.cwiseInverse().cwiseProduct(b));
    EXPECT_LE((scale.cwiseProduct(x) - ref).norm(), 1e-8 * ref.norm()) << "trial " << trial;
    EXPECT_LE((a * x - b).norm(), 1e-12 * a.norm() * x.norm()) << "trial " << trial;  // backward stable
  }
  // Only the lower triangle is read.
  M a = M::Identity() * 2.0;
  a(0, 10) = 1e300;
  V x;
  ASSERT_TRUE(cholesky_solve<11>(a, V::Ones(), x));
  EXPECT_TRUE(x.isApprox(V::Constant(0.5)));
}

TEST(LevenbergMarquardt, CholeskySolveRefusesWhatIsNotPositiveDefinite) {
  using M = Eigen::Matrix<double, 3, 3>;
  using V = Eigen::Matrix<double, 3, 1>;
  const V b(1.0, 2.0, 3.0);
  const V untouched(7.0, 7.0, 7.0);
  M indefinite;
  indefinite << 1, 2, 0, 2, 1, 0, 0, 0, 1;  // eigenvalues 3, -1, 1
  M singular = M::Zero();
  singular(0, 0) = 1.0;
  M nan = M::Identity();
  nan(2, 1) = std::numeric_limits<double>::quiet_NaN();
  M inf = M::Identity();
  inf(1, 1) = kInf;
  for (const M& a : {indefinite, singular, nan, inf}) {
    V x = untouched;
    EXPECT_FALSE(cholesky_solve<3>(a, b, x)) << a;
    EXPECT_EQ(x, untouched);
  }
}

}  // namespace
}  // namespace sqpose::lm
