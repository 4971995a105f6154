// SPDX-License-Identifier: BSD-3-Clause
// The solver on problems with known answers: linear least squares (one step), a curve
// fit with noise-free data (exact recovery), Rosenbrock, and bounds that bind.
#include "sqpose/core/lm/levenberg_marquardt.hpp"

#include <gtest/gtest.h>

#include <cmath>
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

}  // namespace
}  // namespace sqpose::lm
