// SPDX-License-Identifier: BSD-3-Clause
// The candidates of the multi-scale fit: the keep_starts best of the three PCA starts after
// their short solves at the first usable scale (by the start score), each warm-started from
// scale to scale and stopped by its own eq. 4 change; the one with the best score on the
// evaluation set wins.
#pragma once

#include <cstddef>

#include "kernels.hpp"
#include "objective.hpp"
#include "parameters.hpp"
#include "starts.hpp"
#include "sqpose/core/fit/superquadric_fit.hpp"
#include "sqpose/core/lm/levenberg_marquardt.hpp"

namespace sqpose::fit {

/// The radial residual's Gaussian-uniform mixture (MultiscaleOptions::outlier_prior) at a
/// scale: sigma a candidate's estimate, never below a quarter of the voxel (centroids of
/// coarse voxels sit that far off a curved surface); the uniform part spread over twice
/// the object's extent. Off for the other residuals.
struct Mixture {
  bool on = false;
  double outlier_prior = 0.0;
  double max_extent = 0.0;  ///< the object's (normalised units)

  /// Sets ob's sigma and kappa for the voxel edge s_norm (normalised units) and the
  /// estimate sigma_hat (0: none yet).
  void set(Objective& ob, double s_norm, double sigma_hat) const;
};

/// What a multi-scale fit returns before it maps back to cloud units.
struct Solution {
  Vector x;                                   ///< normalised units
  double error = kInf;                        ///< eq. 4 on the evaluation set
  int scales_used = 0;                        ///< 0: no scale could be solved
  std::size_t points_used = 0;                ///< voxels (points) of the last solve
  lm::Termination termination = lm::Termination::evaluation_failed;
};

class CandidateSet {
 public:
  /// `eval_set` is the evaluation set of eq. 4; ob is the objective every solve and score
  /// uses (the mixture's sigma set on it per solve); iterations counts every LM iteration.
  CandidateSet(const Start& start, const MultiscaleOptions& o, const Mixture& mixture, const PointSet& eval_set,
               Objective& ob, int& iterations);

  bool empty() const { return count_ == 0; }

  /// The short solves (MultiscaleOptions::start_iterations) from each of the three starts
  /// on `set`, whose voxel edge is s_norm (normalised units), ranked by the start score.
  StartSolves solve_starts(const PointSet& set, double s_norm);

  /// Takes the keep_starts best of `solves` that could be scored as the candidates.
  void admit(const StartSolves& solves);

  /// One scale: each candidate still running solves on `set` (voxel edge s_norm) from where
  /// it is, and stops when its eq. 4 error changed by less than tau.
  void solve_scale(const PointSet& set, double s_norm);

  /// With several candidates and prune_ratio > 0: those whose score on `set` is above
  /// prune_ratio times the best one's stop here (dropped).
  void prune(const PointSet& set);

  /// Whether a candidate is left running (not stopped by its eq. 4 change).
  bool running() const;

  /// The winner: the best score on the evaluation set (one candidate: itself), the mixture
  /// at the last scale's voxel edge s_last_norm; scales_used 0 when none solved a scale.
  Solution winner(double s_last_norm);

 private:
  struct Candidate {
    Vector x;
    int which = 0;  ///< the start it came from
    double e_prev = kInf;  ///< eq. 4 error at its last scale; at first its start's
    bool done = false;
    int used = 0;  ///< scales solved
    std::size_t points_used = 0;
    lm::Termination term = lm::Termination::evaluation_failed;
    double sigma_hat = 0.0;  ///< radial: the mixture's sigma from its last E-step (normalised)
  };

  /// The radial mixture's E-step for c on `set`: sigma^2 = the posterior-weighted mean r^2.
  void estimate_sigma(Candidate& c, const PointSet& set) const;

  const Start& start_;
  const MultiscaleOptions& options_;
  lm::Options start_lm_;  ///< the short start solves' options
  Mixture mixture_;
  PointSet eval_set_;
  Objective& ob_;
  int& iterations_;
  Candidate candidates_[3];
  int count_ = 0;
};

}  // namespace sqpose::fit
