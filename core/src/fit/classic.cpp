// SPDX-License-Identifier: BSD-3-Clause
// The full-cloud fit (Solina & Bajcsy 1990): superquadric_fit.hpp's fit_classic.
#include "sqpose/core/fit/superquadric_fit.hpp"

#include "normalised_cloud.hpp"
#include "objective.hpp"
#include "starts.hpp"

namespace sqpose {

Result<FitResult> fit_classic(PointSpan cloud, const ClassicOptions& options, FitWorkspace& ws) {
  using namespace fit;
  ws.ne = 0;  // no evaluation set (evaluation_error)
  std::size_t finite = 0;
  SQPOSE_TRY(load_cloud(cloud, ws, finite));
  auto st = make_starts(ws, options.bounds, nullptr);
  if (!st) return unexpected(st.error());
  const PointSet all{ws.x, ws.y, ws.z, ws.n};
  int iterations = 0;
  lm::Termination term = lm::Termination::evaluation_failed;
  bool solved = false;
  int which = 0;
  const Objective rb{options.robust_scale};
  const Vector x = best_of_starts(*st, all, options.lm, rb, iterations, term, solved, which);
  if (!solved) return unexpected(Errc::numerical_failure, "no start could be evaluated");
  FitResult r = finish(x, ws);
  r.error = mean_algebraic(x, all);
  r.points_in = cloud.size();
  r.points_finite = finite;
  r.points_used = ws.n;
  r.scales_used = 1;
  r.iterations = iterations;
  r.termination = term;
  return r;
}

}  // namespace sqpose
