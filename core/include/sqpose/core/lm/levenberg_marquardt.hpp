// SPDX-License-Identifier: BSD-3-Clause
// A small bounded Levenberg-Marquardt solver for problems with a fixed number of
// parameters and any number of residuals. The problem accumulates J^T J and J^T r point
// by point, so memory does not depend on the number of residuals; the solver keeps only
// N x N state on the stack. Nothing is allocated; every linear solve and every cost
// evaluation is checked.
//
// Algorithm: Marquardt damping (J^T J + mu * diag(J^T J)) dx = -J^T r, gain ratio rho with
// Nielsen's update (Madsen, Nielsen, Tingleff, "Methods for non-linear least squares
// problems", 2004, sec. 3.2), as Ceres' tiny_solver.h does; plus, unlike tiny_solver:
// box bounds by projection with an active set (a parameter at a bound whose gradient
// points outwards is held fixed for the step), a manifold "plus" supplied by the problem
// (e.g. for rotations), the gain ratio computed on the step actually taken after
// projection, a relative (not absolute) cost-change test, and a checked linear solve
// (Eigen's LLT: the damped system is positive definite, so the pivoting of LDLT, 6 % of a
// 15k-point multi-scale fit, buys nothing).
#pragma once

#include <algorithm>
#include <cmath>
#include <cstdint>
#include <limits>

#include <Eigen/Core>

#include "sqpose/core/capacity.hpp"

namespace sqpose::lm {

/// Why the solver stopped.
enum class Termination : std::uint8_t {
  gradient_small,     ///< max |J^T r| (free parameters) <= gradient_tolerance
  step_small,         ///< |dx| <= step_tolerance * (|x| + step_tolerance)
  cost_change_small,  ///< an accepted step changed the cost by <= cost_tolerance * cost
  max_iterations,     ///< the iteration cap was reached (not necessarily converged)
  deadline,           ///< the caller's deadline expired
  linear_solve_failed,///< the damped system could not be solved at any damping tried
  evaluation_failed,  ///< the problem could not evaluate the start point (non-finite)
};

constexpr const char* to_string(Termination t) noexcept {
  switch (t) {
    case Termination::gradient_small: return "gradient_small";
    case Termination::step_small: return "step_small";
    case Termination::cost_change_small: return "cost_change_small";
    case Termination::max_iterations: return "max_iterations";
    case Termination::deadline: return "deadline";
    case Termination::linear_solve_failed: return "linear_solve_failed";
    case Termination::evaluation_failed: return "evaluation_failed";
  }
  return "unknown";
}

/// True for the terminations that mean "converged".
constexpr bool converged(Termination t) noexcept {
  return t == Termination::gradient_small || t == Termination::step_small ||
         t == Termination::cost_change_small;
}

/// An optional deadline: core has no clock, so the caller supplies one.
struct Deadline {
  bool (*expired)(const void* context) = nullptr;
  const void* context = nullptr;
  bool check() const { return expired != nullptr && expired(context); }
};

struct Options {
  int max_iterations = 50;            ///< hard cap, clamped to capacity::kMaxLmIterations
  double gradient_tolerance = 1e-12;  ///< on max |J^T r| over the free parameters
  double step_tolerance = 1e-6;       ///< relative step size
  double cost_tolerance = 1e-6;       ///< relative cost change of an accepted step
  double initial_mu = 1e-4;           ///< initial damping, relative to diag(J^T J)
  Deadline deadline{};
};

struct Summary {
  Termination termination = Termination::max_iterations;
  int iterations = 0;           ///< accepted + rejected steps
  int accepted = 0;             ///< accepted steps
  double initial_cost = 0.0;    ///< 0.5 * sum r^2 at the start
  double final_cost = 0.0;      ///< 0.5 * sum r^2 at the returned parameters
};

/// Solves a x = b for a symmetric positive definite `a` (only its lower triangle is read)
/// by a Cholesky factorisation a = L L^T and two triangular solves, written out for the
/// small fixed N of the fits and unrolled (a fraction of the instructions of Eigen's LLT
/// and triangular solves, which go through their general kernels). False, and x
/// untouched, when `a` is not positive definite (a pivot not > 0: NaN fails too) or the
/// factor or the solution is not finite.
template <int N>
bool cholesky_solve(const Eigen::Matrix<double, N, N>& a, const Eigen::Matrix<double, N, 1>& b,
                    Eigen::Matrix<double, N, 1>& x) {
  double l[N][N];  // the factor, row-major, lower triangle
  double inv_diag[N];
#pragma GCC unroll 16
  for (int j = 0; j < N; ++j) {
    double d = a(j, j);
    for (int k = 0; k < j; ++k) d -= l[j][k] * l[j][k];
    if (!(d > 0.0) || !(d < std::numeric_limits<double>::infinity())) return false;
    const double ljj = std::sqrt(d);
    l[j][j] = ljj;
    inv_diag[j] = 1.0 / ljj;
#pragma GCC unroll 16
    for (int i = j + 1; i < N; ++i) {
      double s = a(i, j);
      for (int k = 0; k < j; ++k) s -= l[i][k] * l[j][k];
      l[i][j] = s * inv_diag[j];
      if (!std::isfinite(l[i][j])) return false;
    }
  }
  double y[N];
  for (int i = 0; i < N; ++i) {  // L y = b
    double s = b[i];
    for (int k = 0; k < i; ++k) s -= l[i][k] * y[k];
    y[i] = s * inv_diag[i];
  }
  for (int i = N - 1; i >= 0; --i) {  // L^T x = y
    double s = y[i];
    for (int k = i + 1; k < N; ++k) s -= l[k][i] * y[k];
    y[i] = s * inv_diag[i];
  }
  for (int i = 0; i < N; ++i)
    if (!std::isfinite(y[i])) return false;
  for (int i = 0; i < N; ++i) x[i] = y[i];
  return true;
}

/// The active set at x: free[i] false for a parameter pinned at a bound by a gradient
/// pointing out of the box. Returns the largest |gradient| of the free ones.
template <int N>
inline double free_parameters(const Eigen::Matrix<double, N, 1>& x, const Eigen::Matrix<double, N, 1>& jtr,
                              const Eigen::Matrix<double, N, 1>& lo, const Eigen::Matrix<double, N, 1>& hi,
                              Eigen::Matrix<bool, N, 1>& free) {
  double gmax = 0.0;
  for (int i = 0; i < N; ++i) {
    const bool pinned = (x[i] <= lo[i] && jtr[i] > 0.0) || (x[i] >= hi[i] && jtr[i] < 0.0);
    free[i] = !pinned;
    if (!pinned) gmax = std::max(gmax, std::abs(jtr[i]));
  }
  return gmax;
}

/// The damped system a dx = rhs of one step: a = jtj + mu diag(jtj) (the diagonal clamped
/// to [1e-12, 1e32]), rhs = -jtr, on the free parameters; a fixed one gets an identity row
/// and column and a zero right-hand side.
template <int N>
inline void damped_system(const Eigen::Matrix<double, N, N>& jtj, const Eigen::Matrix<double, N, 1>& jtr,
                          double mu, const Eigen::Matrix<bool, N, 1>& free, Eigen::Matrix<double, N, N>& a,
                          Eigen::Matrix<double, N, 1>& rhs) {
  a = jtj;
  rhs = -jtr;
  for (int i = 0; i < N; ++i) {
    const double d = std::clamp(jtj(i, i), 1e-12, 1e32);
    a(i, i) += mu * d;
    if (!free[i]) {
      a.row(i).setZero();
      a.col(i).setZero();
      a(i, i) = 1.0;
      rhs[i] = 0.0;
    }
  }
}

/// Solves min 0.5 * sum r_i(x)^2 over the box [problem.lower(), problem.upper()].
///
/// Problem must provide:
///   static constexpr int kParams;
///   using Vector = Eigen::Matrix<double, kParams, 1>;
///   using Matrix = Eigen::Matrix<double, kParams, kParams>;
///   bool linearize(const Vector& x, Matrix& jtj, Vector& jtr, double& cost) const;
///   Vector plus(const Vector& x, const Vector& dx) const;   // x [+] dx, inside the box
///   const Vector& lower() const;  const Vector& upper() const;  // +-inf where unbounded
/// The step dx lives in the tangent space at x; plus() maps it (e.g. a rotation update)
/// and clamps into the box. For bounded coordinates, plus must be x + dx clamped.
/// Allocation: none. The returned x is never worse than the start.
template <typename Problem>
Summary solve(const Problem& problem, typename Problem::Vector& x, const Options& options) {
  using Vector = typename Problem::Vector;
  using Matrix = typename Problem::Matrix;
  constexpr int N = Problem::kParams;

  Summary summary;
  Matrix jtj;
  Vector jtr;
  double cost = 0.0;
  if (!problem.linearize(x, jtj, jtr, cost) || !std::isfinite(cost) || !jtj.allFinite() ||
      !jtr.allFinite()) {
    summary.termination = Termination::evaluation_failed;
    return summary;
  }
  summary.initial_cost = summary.final_cost = cost;

  const int max_iterations = std::min(options.max_iterations, capacity::kMaxLmIterations);
  double mu = options.initial_mu;
  double nu = 2.0;
  const Vector& lo = problem.lower();
  const Vector& hi = problem.upper();

  for (int it = 0; it < max_iterations; ++it) {
    if (options.deadline.check()) {
      summary.termination = Termination::deadline;
      return summary;
    }
    Eigen::Matrix<bool, N, 1> free;
    const double gmax = free_parameters<N>(x, jtr, lo, hi, free);
    if (gmax <= options.gradient_tolerance) {
      summary.termination = Termination::gradient_small;
      return summary;
    }

    Matrix a;
    Vector rhs;
    damped_system<N>(jtj, jtr, mu, free, a, rhs);
    // Positive definite unless jtj is broken: mu > 0 lifts every free diagonal entry.
    Vector dx;
    const bool solved = cholesky_solve<N>(a, rhs, dx);
    ++summary.iterations;
    if (!solved) {
      // Heavier damping makes the system diagonally dominant; give up only when even
      // that fails.
      mu *= nu;
      nu *= 2.0;
      if (mu > 1e32) {
        summary.termination = Termination::linear_solve_failed;
        return summary;
      }
      continue;
    }

    const Vector x_new = problem.plus(x, dx);
    // The step actually taken on the bounded coordinates (plus() clamps them).
    Vector step = dx;
    for (int i = 0; i < N; ++i)
      if (std::isfinite(lo[i]) || std::isfinite(hi[i])) step[i] = x_new[i] - x[i];
    if (step.norm() <= options.step_tolerance * (x.norm() + options.step_tolerance)) {
      summary.termination = Termination::step_small;
      return summary;
    }

    // Linearise at the candidate right away: an accepted step (the common case) then
    // needs no second pass over the residuals.
    Matrix jtj_new;
    Vector jtr_new;
    double cost_new = 0.0;
    const bool ok = problem.linearize(x_new, jtj_new, jtr_new, cost_new) && std::isfinite(cost_new) &&
                    jtj_new.allFinite() && jtr_new.allFinite();
    // Predicted reduction of the quadratic model on the step taken.
    const double predicted = -(jtr.dot(step) + 0.5 * step.dot(jtj * step));
    const double rho = (ok && predicted > 0.0) ? (cost - cost_new) / predicted : -1.0;

    if (rho > 0.0) {
      const double change = cost - cost_new;
      x = x_new;
      jtj = jtj_new;
      jtr = jtr_new;
      cost = cost_new;
      ++summary.accepted;
      summary.final_cost = cost;
      const double tmp = 2.0 * rho - 1.0;
      mu *= std::max(1.0 / 3.0, 1.0 - tmp * tmp * tmp);
      nu = 2.0;
      if (change <= options.cost_tolerance * cost_new) {
        summary.termination = Termination::cost_change_small;
        return summary;
      }
    } else {
      mu *= nu;
      nu *= 2.0;
      if (mu > 1e32) {  // no descent direction left at any damping
        summary.termination = Termination::step_small;
        return summary;
      }
    }
  }
  summary.termination = Termination::max_iterations;
  return summary;
}

}  // namespace sqpose::lm
