// SPDX-License-Identifier: BSD-3-Clause
// The full-cloud fit (Solina & Bajcsy 1990): superquadric_fit.hpp's fit_classic.
#include "sqpose/core/fit/superquadric_fit.hpp"

#include "normalised_cloud.hpp"
#include "objective.hpp"
#include "starts.hpp"

namespace sqpose {

Result<FitResult> fit_classic(PointSpan cloud, const ClassicOptions& options, FitWorkspace& ws) {
  ws.eval.n = 0;  // no evaluation set (evaluation_error)
  SQPOSE_TRY(fit::validate(options.bounds));
  std::size_t finite = 0;
  SQPOSE_TRY(fit::load_cloud(cloud, ws, finite));
  auto start = fit::make_starts(ws, options.bounds, nullptr);
  if (!start) return unexpected(start.error());
  const fit::PointSet all = fit::point_set(ws.cloud);
  int iterations = 0;
  const fit::Objective ob{options.robust_scale};
  const fit::BestStart best = fit::best_of_starts(*start, all, options.lm, ob, iterations);
  if (!best.solved) return unexpected(Errc::numerical_failure, "no start could be evaluated");
  FitResult r = fit::finish(best.x, ws);
  r.error = fit::mean_algebraic(best.x, all);
  r.points_in = cloud.size();
  r.points_finite = finite;
  r.points_used = ws.cloud.n;
  r.scales_used = 1;
  r.iterations = iterations;
  r.termination = best.termination;
  return r;
}

}  // namespace sqpose
