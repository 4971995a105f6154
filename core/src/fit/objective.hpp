// SPDX-License-Identifier: BSD-3-Clause
// What the fits minimise (Objective), the score that compares their candidates, and the
// LM solves from the starts.
#pragma once

#include "kernels.hpp"
#include "parameters.hpp"
#include "silhouette_term.hpp"
#include "starts.hpp"
#include "sqpose/core/fit/support_plane.hpp"
#include "sqpose/core/lm/levenberg_marquardt.hpp"

namespace sqpose::fit {

/// The eq. 4 error of x over the set: sum w (F^e1 - 1)^2 / n (weights of mean 1, or none).
double mean_algebraic(const Vector& x, const PointSet& s);

/// What a fit minimises beyond Solina's residuals: the robust loss (Cauchy with scale c
/// on the algebraic residual u = F^e1 - 1; 0: least squares) and the support-plane prior
/// (normalised units).
struct Objective {
  double c = 0.0;
  bool plane = false;
  SupportPlane support{};
  double plane_weight = 0.0;
  /// The radial residual instead of the algebraic one: under a Gaussian-uniform mixture
  /// (sigma, and kappa as in Loss), or (size_k > 0) times the size factor abar^size_k
  /// under the Cauchy loss of scale c (in u's units, as the algebraic one: c abar / 2 as a
  /// distance), the plane gap under the same loss.
  bool radial = false;
  double size_k = 0.0;
  double sigma = 0.0;
  double kappa = 0.0;
  /// The silhouette residuals (field == nullptr: none), with their weight.
  SilhouetteTerm silhouette{};
  double silhouette_weight = 0.0;
};

/// The mixture loss of the radial residual at the objective's sigma and kappa.
Loss mixture_loss(const Objective& ob);

/// The score that compares starts and candidates, free of the size factors so that it
/// compares solids of different sizes: sum w rho(u) (radial: rho(r)) over `set`, plus the
/// prior as set.n points with the gap's u (radial: the gap; sized: under the points' loss,
/// as in the solves), plus the silhouette's samples as their share of the points. The sized
/// residual's score measures each candidate in distances with the Cauchy scale of its own
/// size (c abar / 2), so of two candidates that fit alike it prefers the smaller (the score
/// grows about as abar^2): part of that residual's smallest-solid prior, and it ranks them
/// better than a size-free score does.
double score(const Vector& x, const PointSet& set, const Objective& ob);

/// One LM solve on `set` from x within [lower, upper], its iterations added to
/// `iterations`. The Cauchy scale on r = vol u and the prior's weight are fixed for the
/// solve at the start's vol and size, so the cost LM sees is consistent. x is left as it
/// was when the solve could not be evaluated (termination evaluation_failed).
lm::Summary solve_set(const PointSet& set, const Vector& lower, const Vector& upper, Vector& x,
                      const lm::Options& lmo, const Objective& ob, int& iterations);

/// The solves from each of the three starts on `set`, their scores (kInf: not solved) and
/// the starts ordered by score, ties to the lower index.
struct StartSolves {
  Vector x[3];
  lm::Termination term[3];
  double score[3];
  int order[3] = {0, 1, 2};
};

/// The solve from each of the three starts on `set` (without the silhouette, which the
/// score that ranks them counts).
StartSolves solve_starts(const Start& start, const PointSet& set, const lm::Options& lmo, const Objective& ob,
                         int& iterations);

/// The best of the solves from each start (lowest score).
struct BestStart {
  Vector x;  ///< its parameters (the first start when none was solved)
  lm::Termination termination = lm::Termination::evaluation_failed;
  bool solved = false;  ///< false: no start could be evaluated
};

BestStart best_of_starts(const Start& start, const PointSet& set, const lm::Options& lmo, const Objective& ob,
                         int& iterations);

}  // namespace sqpose::fit
