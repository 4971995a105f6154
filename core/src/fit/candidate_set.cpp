// SPDX-License-Identifier: BSD-3-Clause
// The multi-scale fit's candidates (candidate_set.hpp).
#include "candidate_set.hpp"

#include <algorithm>
#include <cmath>

namespace sqpose::fit {

void Mixture::set(Objective& ob, double s_norm, double sigma_hat) const {
  if (!on) return;
  const double floor = 0.25 * s_norm;
  ob.sigma = std::max(sigma_hat > 0.0 ? sigma_hat : 2.0 * floor, floor);
  const double w = outlier_prior;
  ob.kappa = w / (1.0 - w) * std::sqrt(2.0 * 3.141592653589793) * ob.sigma / (2.0 * max_extent);
}

CandidateSet::CandidateSet(const Start& start, const MultiscaleOptions& o, const Mixture& mixture,
                           const PointSet& eval_set, Objective& ob, int& iterations)
    : start_(start), options_(o), start_lm_(o.lm), mixture_(mixture), eval_set_(eval_set), ob_(ob),
      iterations_(iterations) {
  start_lm_.max_iterations = std::min(o.start_iterations, o.lm.max_iterations);
}

StartSolves CandidateSet::solve_starts(const PointSet& set, double s_norm) {
  mixture_.set(ob_, s_norm, 0.0);
  return fit::solve_starts(start_, set, start_lm_, ob_, iterations_);
}

void CandidateSet::admit(const StartSolves& solves) {
  const int keep = std::clamp(options_.keep_starts, 1, 3);
  for (int j = 0; j < keep; ++j) {
    const int k = solves.order[j];
    if (!(solves.score[k] < kInf)) break;
    Candidate& c = candidates_[count_++];
    c.x = solves.x[k];
    c.which = k;
    c.term = solves.term[k];
    c.e_prev = mean_algebraic(start_.starts[k], eval_set_);
  }
}

void CandidateSet::solve_scale(const PointSet& set, double s_norm) {
  for (int j = 0; j < count_; ++j) {
    Candidate& c = candidates_[j];
    if (c.done) continue;
    mixture_.set(ob_, s_norm, c.sigma_hat);
    Vector y = c.x;
    const lm::Summary sum =
        solve_set(set, start_.lower[c.which], start_.upper[c.which], y, options_.lm, ob_, iterations_);
    if (sum.termination == lm::Termination::evaluation_failed) continue;  // still running
    c.x = y;
    c.term = sum.termination;
    ++c.used;
    c.points_used = set.n;
    if (mixture_.on) estimate_sigma(c, set);
    const double e_i = mean_algebraic(c.x, eval_set_);
    c.done = std::abs(c.e_prev - e_i) < options_.tau;
    c.e_prev = e_i;
  }
}

void CandidateSet::estimate_sigma(Candidate& c, const PointSet& set) const {
  double wpr2 = 0.0, wp = 0.0;
  radial_posterior_moments(unpack(c.x, false), set, mixture_loss(ob_), wpr2, wp);
  if (wp > 0.0 && std::isfinite(wpr2)) c.sigma_hat = std::sqrt(wpr2 / wp);
}

void CandidateSet::prune(const PointSet& set) {
  if (count_ < 2 || !(options_.prune_ratio > 0.0)) return;
  double sc[3], best_sc = kInf;
  for (int j = 0; j < count_; ++j) {
    sc[j] = candidates_[j].used > 0 ? score(candidates_[j].x, set, ob_) : kInf;
    best_sc = std::min(best_sc, sc[j]);
  }
  int kept = 0;
  for (int j = 0; j < count_; ++j)
    if (sc[j] <= options_.prune_ratio * best_sc) candidates_[kept++] = candidates_[j];
  count_ = kept;
}

bool CandidateSet::running() const {
  for (int j = 0; j < count_; ++j)
    if (!candidates_[j].done) return true;
  return false;
}

Solution CandidateSet::winner(double s_last_norm) {
  if (count_ == 0) return {};
  int best = 0;
  if (count_ > 1) {
    double best_score = kInf;
    double sigma_min = kInf;
    for (int j = 0; j < count_; ++j) sigma_min = std::min(sigma_min, candidates_[j].sigma_hat);
    mixture_.set(ob_, s_last_norm, sigma_min);
    for (int j = 0; j < count_; ++j) {
      if (candidates_[j].used == 0) continue;
      const double sc = score(candidates_[j].x, eval_set_, ob_);
      if (sc < best_score) {
        best_score = sc;
        best = j;
      }
    }
  }
  const Candidate& c = candidates_[best];
  if (c.used == 0) return {};
  return Solution{c.x, c.e_prev, c.used, c.points_used, c.term};
}

}  // namespace sqpose::fit
