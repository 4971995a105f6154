// SPDX-License-Identifier: BSD-3-Clause
// The objective, the score and the solves (objective.hpp).
#include "objective.hpp"

#include <algorithm>
#include <cmath>

#include "solina_problem.hpp"

namespace sqpose::fit {
namespace {

/// The loss of the radial residual without its size factor: the mixture, or (size_k > 0)
/// Cauchy's with u's scale c as a distance on a solid of mean semi-axis abar (u ~ 2 delta /
/// abar).
Loss radial_loss(const Vector& x, const Objective& ob) {
  if (ob.size_k == 0.0) return mixture_loss(ob);
  const double abar = mean_semi_axis(x);
  const float c = static_cast<float>(0.5 * ob.c * abar);
  return Loss{c * c};
}

/// A point lying delta off the surface of a solid with mean semi-axis abar has
/// u ~ 2 delta / abar: the prior's gap, in those units, for one point.
double plane_u(const Vector& x, const Objective& ob, double gap) {
  const double abar = mean_semi_axis(x);
  return ob.plane_weight * 2.0 * gap / abar;
}

}  // namespace

double mean_algebraic(const Vector& x, const PointSet& s) {
  if (s.n == 0) return 0.0;
  return loss_sum(unpack(x, false), s, Loss{}) / static_cast<double>(s.n);
}

Loss mixture_loss(const Objective& ob) {
  return Loss{0.0f, static_cast<float>(2.0 * ob.sigma * ob.sigma), static_cast<float>(ob.kappa)};
}

double score(const Vector& x, const PointSet& set, const Objective& ob) {
  if (ob.radial) {
    // Radial residuals are distances: a gap of delta weighs like every point delta off.
    const Loss loss = radial_loss(x, ob);
    double sc = loss_sum_radial(unpack(x, false), set, loss);
    if (ob.plane) {
      const double g = support_gap(unpack_superquadric(x), ob.support), w2 = ob.plane_weight * ob.plane_weight;
      const double c2 = loss.c2;
      sc += static_cast<double>(set.n) * w2 * (ob.size_k != 0.0 && c2 > 0.0 ? c2 * std::log1p(g * g / c2) : g * g);
    }
    if (ob.silhouette.field != nullptr)
      sc += static_cast<double>(set.n) / kSilSamples * ob.silhouette_weight * ob.silhouette_weight *
            silhouette_sum(x, ob.silhouette);
    return sc;
  }
  double sc = loss_sum(unpack(x, false), set, Loss{static_cast<float>(ob.c * ob.c)});
  if (ob.plane) {
    const double u = plane_u(x, ob, support_gap(unpack_superquadric(x), ob.support));
    sc += static_cast<double>(set.n) * u * u;
  }
  if (ob.silhouette.field != nullptr) {
    const double abar = mean_semi_axis(x);
    const double k = 2.0 * ob.silhouette_weight / abar;  // delta -> u, as plane_u
    sc += static_cast<double>(set.n) / kSilSamples * k * k * silhouette_sum(x, ob.silhouette);
  }
  return sc;
}

lm::Summary solve_set(const PointSet& set, const Vector& lower, const Vector& upper, Vector& x,
                      const lm::Options& lmo, const Objective& ob, int& iterations) {
  const double vol = std::sqrt(x[kA] * x[kA + 1] * x[kA + 2]);
  const float cauchy = static_cast<float>(ob.c * vol);
  const double root_n = std::sqrt(static_cast<double>(set.n));
  // The radial residual's size factor at the start (1 without one).
  const double rvol = size_factor(x, ob.size_k);
  // Algebraic: r = lambda gap with lambda^2 gap^2 = set.n (vol u)^2 (each weight has mean
  // 1); radial: lambda^2 gap^2 = set.n (rvol gap)^2 weight^2.
  PlaneTerm plane{ob.support, ob.radial ? root_n * rvol * ob.plane_weight : root_n * vol * plane_u(x, ob, 1.0)};
  Loss loss = ob.radial ? radial_loss(x, ob) : Loss{cauchy * cauchy};
  if (ob.radial && ob.size_k != 0.0) {
    loss.c2 *= static_cast<float>(rvol * rvol);
    // The gap under the points' loss: a gap of delta costs what every point delta off
    // does. Least squares on it made the prior a hard constraint (far above the points'
    // bounded loss) that the solves met by shrinking the solid.
    plane.c2 = static_cast<double>(set.n) * ob.plane_weight * ob.plane_weight * loss.c2;
  }
  // Silhouette: each of the samples weighs 1/kSilSamples of the points (see
  // MultiscaleOptions::silhouette), in the residual's units.
  SilhouetteTerm sil = ob.silhouette;
  const double per_sample = root_n / std::sqrt(static_cast<double>(kSilSamples)) * ob.silhouette_weight;
  const double abar = mean_semi_axis(x);
  sil.lambda = ob.radial ? per_sample * rvol : per_sample * vol * 2.0 / abar;  // delta -> vol u, as plane_u
  SolinaProblem problem(set, lower, upper, loss, ob.plane ? &plane : nullptr, ob.radial, ob.size_k,
                        sil.field != nullptr ? &sil : nullptr);
  Vector y = x;
  lm::Summary sum = lm::solve(problem, y, lmo);
  iterations += sum.iterations;
  if (sum.termination == lm::Termination::evaluation_failed || !y.allFinite()) {
    sum.termination = lm::Termination::evaluation_failed;
    return sum;
  }
  x = y;
  return sum;
}

StartSolves solve_starts(const Start& start, const PointSet& set, const lm::Options& lmo, const Objective& ob,
                         int& iterations) {
  StartSolves r;
  // The short start solves skip the silhouette (it costs more than they gain); the score
  // that ranks them counts it.
  Objective solve_ob = ob;
  solve_ob.silhouette.field = nullptr;
  for (int k = 0; k < 3; ++k) {
    r.x[k] = start.starts[k];
    r.term[k] = solve_set(set, start.lower[k], start.upper[k], r.x[k], lmo, solve_ob, iterations).termination;
    r.score[k] = r.term[k] == lm::Termination::evaluation_failed ? kInf : score(r.x[k], set, ob);
    if (!(r.score[k] < kInf)) r.score[k] = kInf;  // NaN ranks last
  }
  // An insertion sort: std::stable_sort allocates.
  for (int a = 1; a < 3; ++a)
    for (int b = a; b > 0 && r.score[r.order[b]] < r.score[r.order[b - 1]]; --b) std::swap(r.order[b], r.order[b - 1]);
  return r;
}

BestStart best_of_starts(const Start& start, const PointSet& set, const lm::Options& lmo, const Objective& ob,
                         int& iterations) {
  const StartSolves r = solve_starts(start, set, lmo, ob, iterations);
  const int best = r.order[0];
  if (!(r.score[best] < kInf)) return BestStart{start.starts[0]};
  return BestStart{r.x[best], r.term[best], true};
}

}  // namespace sqpose::fit
