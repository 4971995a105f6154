// SPDX-License-Identifier: BSD-3-Clause
// The multi-scale fit (superquadric_fit.hpp's fit_multiscale): the options checked, the
// normalised cloud and its starts, the objective, the evaluation set, then the candidates
// through the scales from coarse to fine; and evaluation_error on the evaluation set.
#include "sqpose/core/fit/superquadric_fit.hpp"

#include <algorithm>
#include <cmath>
#include <limits>

#include "candidate_set.hpp"
#include "normalised_cloud.hpp"
#include "objective.hpp"
#include "starts.hpp"
#include "sqpose/core/math/order_statistics.hpp"

namespace sqpose::fit {
namespace {

// The density filter's voxel edge, in s_min (MultiscaleOptions::density_filter): twice
// s_min fares better than s_min, for a quarter of the voxels.
constexpr double kDensityLeaf = 2.0;

/// Every check of the options, before any work.
Status validate_options(const MultiscaleOptions& o) {
  if (!(o.s_min > 0.0) || !(o.s_max >= o.s_min) || o.scales < 1 ||
      o.scales > static_cast<int>(capacity::kMaxScales) || !(o.tau >= 0.0))
    return Status(Errc::invalid_argument, "need 0 < s_min <= s_max, 1 <= scales <= kMaxScales, tau >= 0");
  const PlanePrior& prior = o.support;
  const double normal_length = prior.plane.normal.norm();
  if (prior.enabled && (!(normal_length > 0.0) || !std::isfinite(normal_length) ||
                        !std::isfinite(prior.plane.d) || !(prior.weight >= 0.0) || !std::isfinite(prior.weight)))
    return Status(Errc::invalid_argument, "support plane needs a finite non-zero normal, finite d and weight >= 0");
  if (!(o.density_filter >= 0.0 && o.density_filter <= 1.0))
    return Status(Errc::invalid_argument, "density_filter must be in [0, 1]");
  if (!(o.start_leaf_factor >= 1.0) || !std::isfinite(o.start_leaf_factor))
    return Status(Errc::invalid_argument, "start_leaf_factor must be finite and >= 1");
  SQPOSE_TRY(validate(o.bounds));
  if (o.residual == Residual::sized_radial && (!(o.size_exponent > 0.0) || !std::isfinite(o.size_exponent)))
    return Status(Errc::invalid_argument, "size_exponent must be finite and > 0");
  if (o.residual == Residual::radial && !(o.outlier_prior >= 0.0 && o.outlier_prior < 1.0))
    return Status(Errc::invalid_argument, "outlier_prior must be in [0, 1)");
  if (!(o.silhouette_weight >= 0.0) || !std::isfinite(o.silhouette_weight))
    return Status(Errc::invalid_argument, "silhouette_weight must be finite and >= 0");
  if (!(o.free_space_margin >= 0.0) || !std::isfinite(o.free_space_margin))
    return Status(Errc::invalid_argument, "free_space_margin must be finite and >= 0");
  return {};
}

/// The voxel lattice of every grid of the fit, in normalised units.
struct Lattice {
  Vec3f origin;        ///< below the normalised cloud's [-1, 1]^3 by a rounding margin
  VoxelGrid::Box box;  ///< bounds every normalised point
  double inv_scale;    ///< cloud units -> normalised units
  /// The voxel edge s (cloud units) in normalised units.
  double normalised(double s) const { return s * inv_scale; }
  float leaf(double s) const { return static_cast<float>(normalised(s)); }
};

Lattice lattice_of(const FitWorkspace& ws) {
  // The normalised points are finite and inside their box.
  return Lattice{Vec3f(-1.001f, -1.001f, -1.001f), VoxelGrid::Box{ws.box_lo.cast<float>(), ws.box_hi.cast<float>()},
                 1.0 / ws.scale};
}

/// The voxel edges (cloud units) of the coarsest and the finest scale.
struct Leaves {
  double s_max = 0.0;
  double s_min = 0.0;
};

/// Small objects: the coarsest voxel is at most relative_s_max of the object's size (in
/// cloud units), and s_min at most a third of that, so every scale sees the shape.
Leaves leaves_for(const MultiscaleOptions& o, const Start& start, double scale) {
  Leaves l{o.s_max, o.s_min};
  if (o.relative_s_max > 0.0) {
    l.s_max = std::min(l.s_max, o.relative_s_max * start.max_extent * scale);
    l.s_min = std::min(l.s_min, l.s_max / 3.0);
  }
  return l;
}

struct PreparedStarts {
  Start start;
  Leaves leaves;
};

/// The PCA starts and the scales' voxel edges for their extent. With the density filter,
/// the starts again from the sample without its sparse points, and the voxel edges of
/// their extent.
Result<PreparedStarts> prepare_starts(const MultiscaleOptions& o, FitWorkspace& ws, const Lattice& lattice) {
  auto start = make_starts(ws, o.bounds, nullptr);
  if (!start) return unexpected(start.error());
  Leaves leaves = leaves_for(o, *start, ws.scale);
  if (o.density_filter > 0.0) {
    const StartFilter filter{o.density_filter, lattice.leaf(kDensityLeaf * leaves.s_min), lattice.origin,
                             lattice.box};
    start = make_starts(ws, o.bounds, &filter);
    if (!start) return unexpected(start.error());
    leaves = leaves_for(o, *start, ws.scale);
  }
  return PreparedStarts{*start, leaves};
}

/// What the fit minimises, from the options; the cloud's silhouette is built into ws when
/// the options ask for it and the view applies.
Objective build_objective(const MultiscaleOptions& o, FitWorkspace& ws) {
  Objective ob{o.robust_scale};
  ob.radial = o.residual == Residual::radial || o.residual == Residual::sized_radial;
  if (o.residual == Residual::sized_radial) ob.size_k = o.size_exponent;
  const PointArrays<capacity::kMaxCloudPoints>& cloud = ws.cloud;
  if (o.silhouette && o.silhouette_weight > 0.0 &&
      ws.silhouette.build(cloud.x, cloud.y, cloud.z, cloud.n, ws.offset, ws.scale, o.occluded, o.free_space)) {
    ob.silhouette = SilhouetteTerm{&ws.silhouette, ws.offset, ws.scale, 0.0};
    if (o.free_space) ob.silhouette.front_margin = o.free_space_margin * ws.silhouette.depth();
    ob.silhouette_weight = o.silhouette_weight;
  }
  return ob;
}

/// Adds the support prior to ob (the plane in normalised units); returns the plane in
/// cloud units (unit normal).
SupportPlane add_support_prior(const PlanePrior& prior, const FitWorkspace& ws, Objective& ob) {
  const double normal_length = prior.plane.normal.norm();
  const SupportPlane plane{prior.plane.normal / normal_length, prior.plane.d / normal_length};
  ob.plane = true;
  ob.support = {plane.normal, plane.height(ws.offset) / ws.scale};
  ob.plane_weight = prior.weight;
  return plane;
}

/// The object must stand on the plane (`support`, normalised units): its lowest points
/// (the 2 % quantile of the heights, on an even subsample) at most a quarter of its largest
/// extent below the plane and at most one extent above it (its bottom may be hidden). A
/// plane elsewhere would pull the solid to it and wreck the fit.
Status check_plane_under_cloud(FitWorkspace& ws, const Start& start, const SupportPlane& support) {
  const PointArrays<capacity::kMaxCloudPoints>& cloud = ws.cloud;
  const std::size_t m = std::min(cloud.n, capacity::kQuantileSamples);
  float* h = ws.plane_heights();
  for (std::size_t j = 0; j < m; ++j) {
    const std::size_t i = j * cloud.n / m;
    h[j] = static_cast<float>(support.height(Vec3d(cloud.x[i], cloud.y[i], cloud.z[i])));
  }
  const std::size_t lo_i = static_cast<std::size_t>(0.02 * static_cast<double>(m - 1));
  float h_lo, h_hi;
  tail_order_statistics(h, m, lo_i, h_lo, h_hi);
  const double lowest = h_lo / start.max_extent;
  if (!(lowest >= -0.25 && lowest <= 1.0))
    return Status(Errc::invalid_argument, lowest < 0.0 ? "the object's points lie below the support plane"
                                                       : "the support plane is too far below the object");
  return {};
}

/// The evaluation set's centroids from the fine grid: an even subsample of at most
/// kMaxEvalPoints of them measures the error as well, for less (the centroids come in scan
/// order, so a stride spreads them over the object); only those centroids are computed.
void take_evaluation_centroids(FitWorkspace& ws) {
  PointArrays<capacity::kMaxVoxels>& eval = ws.eval;
  const std::size_t voxels = ws.fine.size();
  if (voxels > capacity::kMaxEvalPoints) {
    const std::size_t m = capacity::kMaxEvalPoints;
    for (std::size_t j = 0; j < m; ++j) {
      const Vec3f c = ws.fine.centroid(j * voxels / m);
      eval.x[j] = c.x();
      eval.y[j] = c.y();
      eval.z[j] = c.z();
    }
    eval.n = m;
  } else {
    eval.n = voxels;
    ws.fine.centroids({eval.x, eval.n}, {eval.y, eval.n}, {eval.z, eval.n});
  }
}

/// As the scales' voxels: each centroid weighs the points it holds (mean 1), so eq. 4 and
/// the scores are per point of the cloud, and a voxel holding one stray point weighs as
/// little there as in the solves.
void weigh_evaluation_set(FitWorkspace& ws) {
  const std::size_t voxels = ws.fine.size();
  const std::size_t m = ws.eval.n;
  float* w = ws.eval_weight;
  double total = 0.0;
  for (std::size_t j = 0; j < m; ++j) {
    w[j] = static_cast<float>(ws.fine.points_in(j * voxels / m));  // the centroids' voxels
    total += w[j];
  }
  const float inv_mean = static_cast<float>(static_cast<double>(m) / total);
  for (std::size_t j = 0; j < m; ++j) w[j] *= inv_mean;
}

/// The evaluation set of eq. 4 into ws: the s_min voxel centroids, the same at every scale
/// so the errors compare. If they exceed the grid's capacity the voxel is doubled until
/// they fit. Returns the set's voxel edge (cloud units); ws.fine is left holding its grid.
Result<double> build_evaluation_set(const MultiscaleOptions& o, FitWorkspace& ws, const Lattice& lattice,
                                    double s_min) {
  const PointArrays<capacity::kMaxCloudPoints>& cloud = ws.cloud;
  double s_eval = s_min;
  for (;;) {
    const Status vs = ws.fine.build({cloud.x, cloud.n}, {cloud.y, cloud.n}, {cloud.z, cloud.n}, lattice.leaf(s_eval),
                                    lattice.origin, &lattice.box);
    if (vs.ok()) break;
    if (vs.code() != Errc::capacity_exceeded && vs.code() != Errc::out_of_range) return unexpected(vs.error());
    s_eval *= 2.0;
  }
  take_evaluation_centroids(ws);
  if (o.count_weights && o.eval_weights && ws.eval.n > 0) weigh_evaluation_set(ws);
  ws.eval_weighted = o.count_weights && o.eval_weights;
  return s_eval;
}

PointSet evaluation_set(const FitWorkspace& ws) {
  return point_set(ws.eval, ws.eval_weighted ? ws.eval_weight : nullptr);
}

/// The voxel centroids of edge s (cloud units), from the fine grid, into ws.scale_set (and
/// with count_weights their weights into ws.scale_weight).
Status load_scale_set(FitWorkspace& ws, const Lattice& lattice, double s, bool count_weights) {
  SQPOSE_TRY(ws.coarse.build_from(ws.fine, lattice.leaf(s), lattice.origin));
  PointArrays<capacity::kMaxVoxels>& set = ws.scale_set;
  set.n = ws.coarse.size();
  ws.coarse.centroids({set.x, set.n}, {set.y, set.n}, {set.z, set.n});
  if (count_weights && set.n > 0) {
    // Each voxel weighs as many points as it holds (normalised to mean 1), so an
    // isolated flying pixel does not weigh like a dense patch of surface.
    const double mean = static_cast<double>(ws.cloud.n) / static_cast<double>(set.n);
    for (std::size_t v = 0; v < set.n; ++v) ws.scale_weight[v] = static_cast<float>(ws.coarse.points_in(v) / mean);
  }
  return {};
}

PointSet scale_set(const FitWorkspace& ws, bool count_weights) {
  return point_set(ws.scale_set, count_weights ? ws.scale_weight : nullptr);
}

/// The scales from coarse to fine, scale i = 1..N at the voxel edge s_max - (i - 1) delta,
/// never finer than the evaluation set's s_eval: the first usable one admits the candidates,
/// each then solves them, until none is left running. Returns the edge of the last scale
/// with voxels enough (cloud units; leaves.s_max when there was none).
Result<double> run_scales(const MultiscaleOptions& o, FitWorkspace& ws, const Lattice& lattice,
                          const Leaves& leaves, double s_eval, CandidateSet& candidates) {
  const double delta = (leaves.s_max - leaves.s_min) / o.scales;
  double s_last = leaves.s_max;
  for (int i = 1; i <= o.scales; ++i) {
    const double s_i = std::max(leaves.s_max - (i - 1) * delta, s_eval);
    // The first usable scale starts with a short solve from each of the three PCA starts,
    // on the coarser start set when that has voxels enough: built and solved on first,
    // then this scale's own set (a start set the grid cannot build, e.g. an edge beyond
    // float, counts as too few). The start score that ranks them (which matters with
    // keep_starts < 3) is then on the coarser set too.
    StartSolves solves;
    const double s_start = s_i * o.start_leaf_factor;
    const bool coarse_start = candidates.empty() && o.start_leaf_factor > 1.0 &&
                              load_scale_set(ws, lattice, s_start, o.count_weights).ok() &&
                              ws.scale_set.n >= MultiscaleOptions::kMinStartVoxels;
    if (coarse_start) solves = candidates.solve_starts(scale_set(ws, o.count_weights), lattice.normalised(s_start));
    SQPOSE_TRY(load_scale_set(ws, lattice, s_i, o.count_weights));
    if (ws.scale_set.n < static_cast<std::size_t>(kParams)) continue;  // too coarse for this object
    const PointSet set = scale_set(ws, o.count_weights);
    s_last = s_i;
    if (candidates.empty()) {
      if (!coarse_start) solves = candidates.solve_starts(set, lattice.normalised(s_i));
      candidates.admit(solves);
      if (candidates.empty()) continue;
    }
    candidates.solve_scale(set, lattice.normalised(s_i));
    candidates.prune(set);
    if (!candidates.running()) break;
  }
  return s_last;
}

/// Even the finest scale had fewer voxels than parameters (a tiny object): the best start's
/// solve on the evaluation set, or on every point when even that is too small.
Result<Solution> fit_tiny_object(const FitWorkspace& ws, const Start& start, const lm::Options& lmo,
                                 const Objective& ob, int& iterations) {
  const PointSet eval_set = evaluation_set(ws);
  const PointSet all = point_set(ws.cloud);
  const PointSet& set = ws.eval.n >= static_cast<std::size_t>(kParams) ? eval_set : all;
  const BestStart best = best_of_starts(start, set, lmo, ob, iterations);
  if (!best.solved) return unexpected(Errc::numerical_failure, "no start could be evaluated");
  return Solution{best.x, mean_algebraic(best.x, eval_set), 1, set.n, best.termination};
}

}  // namespace
}  // namespace sqpose::fit

namespace sqpose {

double evaluation_error(const Superquadric& sq, const FitWorkspace& ws) {
  if (ws.eval.n == 0 || !(ws.scale > 0.0)) return std::numeric_limits<double>::quiet_NaN();
  Superquadric q = sq;  // into the fit's normalised units
  q.a = sq.a / ws.scale;
  q.t = (sq.t - ws.offset) / ws.scale;
  return fit::mean_algebraic(fit::pack(q), fit::evaluation_set(ws));
}

Result<FitResult> fit_multiscale(PointSpan cloud, const MultiscaleOptions& o, FitWorkspace& ws) {
  ws.eval.n = 0;  // until this cloud's evaluation set is built (evaluation_error)
  SQPOSE_TRY(fit::validate_options(o));
  std::size_t finite = 0;
  SQPOSE_TRY(fit::load_cloud(cloud, ws, finite));
  const fit::Lattice lattice = fit::lattice_of(ws);
  auto prepared = fit::prepare_starts(o, ws, lattice);
  if (!prepared) return unexpected(prepared.error());
  const fit::Start& start = prepared->start;
  fit::Objective ob = fit::build_objective(o, ws);
  SupportPlane plane{};  // cloud units
  if (o.support.enabled) {
    plane = fit::add_support_prior(o.support, ws, ob);
    SQPOSE_TRY(fit::check_plane_under_cloud(ws, start, ob.support));
  }
  auto s_eval = fit::build_evaluation_set(o, ws, lattice, prepared->leaves.s_min);
  if (!s_eval) return unexpected(s_eval.error());

  int iterations = 0;
  const fit::Mixture mixture{ob.radial && ob.size_k == 0.0, o.outlier_prior, start.max_extent};
  fit::CandidateSet candidates(start, o, mixture, fit::evaluation_set(ws), ob, iterations);
  auto s_last = fit::run_scales(o, ws, lattice, prepared->leaves, *s_eval, candidates);
  if (!s_last) return unexpected(s_last.error());
  fit::Solution best = candidates.winner(lattice.normalised(*s_last));
  if (best.scales_used == 0) {
    auto tiny = fit::fit_tiny_object(ws, start, o.lm, ob, iterations);
    if (!tiny) return unexpected(tiny.error());
    best = *tiny;
  }

  FitResult r = fit::finish(best.x, ws);
  r.error = best.error;
  if (o.support.enabled) {
    lift_onto(r.superquadric, plane);  // never below the support
    r.error = evaluation_error(r.superquadric, ws);  // of the solid returned, lifted or not
  }
  r.points_in = cloud.size();
  r.points_finite = finite;
  r.points_set_aside = start.set_aside;
  r.points_used = best.points_used;
  r.scales_used = best.scales_used;
  r.iterations = iterations;
  r.termination = best.termination;
  return r;
}

}  // namespace sqpose
