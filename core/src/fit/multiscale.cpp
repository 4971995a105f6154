// SPDX-License-Identifier: BSD-3-Clause
// The superquadric fits: the per-point kernel (residual and analytic Jacobian of the
// Solina cost), the LM problem over 11 parameters, and the classic and multi-scale
// drivers. The kernel runs in float over structure-of-arrays blocks so that g++
// vectorises it (see core/math/fast_math.hpp); sums are accumulated in double.
#include "sqpose/core/fit/superquadric_fit.hpp"

#include <algorithm>
#include <cmath>
#include <limits>

#include "normalised_cloud.hpp"
#include "objective.hpp"
#include "starts.hpp"
#include "sqpose/core/math/order_statistics.hpp"

namespace sqpose::fit {
namespace {

// The density filter's voxel edge, in s_min (MultiscaleOptions::density_filter; measured on
// the 400-object benchmark: 2 beats 1 on both variants, and costs a quarter of the voxels).
constexpr double kDensityLeaf = 2.0;

}  // namespace
}  // namespace sqpose::fit

namespace sqpose {

double evaluation_error(const Superquadric& sq, const FitWorkspace& ws) {
  using namespace fit;
  if (ws.ne == 0 || !(ws.scale > 0.0)) return std::numeric_limits<double>::quiet_NaN();
  Superquadric q = sq;  // into the fit's normalised units
  q.a = sq.a / ws.scale;
  q.t = (sq.t - ws.offset) / ws.scale;
  return mean_algebraic(pack(q), PointSet{ws.ex, ws.ey, ws.ez, ws.ne, ws.ew_used ? ws.ew : nullptr});
}

Result<FitResult> fit_multiscale(PointSpan cloud, const MultiscaleOptions& o, FitWorkspace& ws) {
  using namespace fit;
  ws.ne = 0;  // until this cloud's evaluation set is built (evaluation_error)
  if (!(o.s_min > 0.0) || !(o.s_max >= o.s_min) || o.scales < 1 ||
      o.scales > static_cast<int>(capacity::kMaxScales) || !(o.tau >= 0.0))
    return unexpected(Errc::invalid_argument, "need 0 < s_min <= s_max, 1 <= scales <= kMaxScales, tau >= 0");
  const PlanePrior& prior = o.support;
  const double normal_length = prior.plane.normal.norm();
  if (prior.enabled && (!(normal_length > 0.0) || !std::isfinite(normal_length) ||
                        !std::isfinite(prior.plane.d) || !(prior.weight >= 0.0) || !std::isfinite(prior.weight)))
    return unexpected(Errc::invalid_argument, "support plane needs a finite non-zero normal, finite d and weight >= 0");
  if (!(o.density_filter >= 0.0 && o.density_filter <= 1.0))
    return unexpected(Errc::invalid_argument, "density_filter must be in [0, 1]");
  if (!(o.start_leaf_factor >= 1.0) || !std::isfinite(o.start_leaf_factor))
    return unexpected(Errc::invalid_argument, "start_leaf_factor must be finite and >= 1");
  std::size_t finite = 0;
  SQPOSE_TRY(load_cloud(cloud, ws, finite));
  auto st = make_starts(ws, o.bounds, nullptr);
  if (!st) return unexpected(st.error());

  // Voxel sizes in normalised units. The normalised cloud lies in [-1, 1]^3 (up to
  // rounding, hence the margin of the lattice origin).
  const Vec3f origin(-1.001f, -1.001f, -1.001f);
  const double inv_scale = 1.0 / ws.scale;
  // The normalised points are finite and inside their box.
  const VoxelGrid::Box box{ws.box_lo.cast<float>(), ws.box_hi.cast<float>()};
  // Small objects: the coarsest voxel is at most relative_s_max of the object's size (in
  // cloud units), and s_min at most a third of that, so every scale sees the shape.
  double s_max = o.s_max, s_min = o.s_min;
  auto set_leaves = [&] {
    s_max = o.s_max;
    s_min = o.s_min;
    if (o.relative_s_max > 0.0) {
      s_max = std::min(s_max, o.relative_s_max * st->max_extent * ws.scale);
      s_min = std::min(s_min, s_max / 3.0);
    }
  };
  set_leaves();
  if (o.density_filter > 0.0) {
    // The start again, from the sample without its sparse points, and the voxel sizes
    // of that start's extent.
    const StartFilter filter{o.density_filter, static_cast<float>(kDensityLeaf * s_min * inv_scale), origin, box};
    st = make_starts(ws, o.bounds, &filter);
    if (!st) return unexpected(st.error());
    set_leaves();
  }
  Objective rb{o.robust_scale};
  rb.radial = o.residual == Residual::radial || o.residual == Residual::sized_radial;
  if (o.residual == Residual::sized_radial) {
    if (!(o.size_exponent > 0.0) || !std::isfinite(o.size_exponent))
      return unexpected(Errc::invalid_argument, "size_exponent must be finite and > 0");
    rb.size_k = o.size_exponent;
  }
  const bool mixture = rb.radial && rb.size_k == 0.0;
  if (o.silhouette && o.silhouette_weight > 0.0 && ws.silhouette.build(ws.x, ws.y, ws.z, ws.n, ws.offset, ws.scale, o.occluded, o.free_space)) {
    rb.silhouette = SilhouetteTerm{&ws.silhouette, ws.offset, ws.scale, 0.0};
    if (o.free_space) rb.silhouette.front_margin = o.free_space_margin * ws.silhouette.depth();
    rb.silhouette_weight = o.silhouette_weight;
  }
  if (mixture && !(o.outlier_prior >= 0.0 && o.outlier_prior < 1.0))
    return unexpected(Errc::invalid_argument, "outlier_prior must be in [0, 1)");
  if (!(o.silhouette_weight >= 0.0) || !std::isfinite(o.silhouette_weight))
    return unexpected(Errc::invalid_argument, "silhouette_weight must be finite and >= 0");
  if (!(o.free_space_margin >= 0.0) || !std::isfinite(o.free_space_margin))
    return unexpected(Errc::invalid_argument, "free_space_margin must be finite and >= 0");
  // The plane in cloud units (unit normal) and in normalised ones: p = offset + scale p'.
  SupportPlane plane{};
  if (prior.enabled) {
    plane = {prior.plane.normal / normal_length, prior.plane.d / normal_length};
    rb.plane = true;
    rb.support = {plane.normal, plane.height(ws.offset) / ws.scale};
    rb.plane_weight = prior.weight;
    // The object must stand on the plane: its lowest points (the 2 % quantile of the
    // heights, on an even subsample) at most a quarter of its largest extent below the
    // plane and at most one extent above it (its bottom may be hidden). A plane elsewhere
    // would pull the solid to it and wreck the fit.
    const std::size_t m = std::min(ws.n, capacity::kQuantileSamples);
    float* h = ws.sample[0];
    for (std::size_t j = 0; j < m; ++j) {
      const std::size_t i = j * ws.n / m;
      h[j] = static_cast<float>(rb.support.height(Vec3d(ws.x[i], ws.y[i], ws.z[i])));
    }
    const std::size_t lo_i = static_cast<std::size_t>(0.02 * static_cast<double>(m - 1));
    float h_lo, h_hi;
    tail_order_statistics(h, m, lo_i, h_lo, h_hi);
    const double lowest = h_lo / st->max_extent;
    if (!(lowest >= -0.25 && lowest <= 1.0))
      return unexpected(Errc::invalid_argument, lowest < 0.0 ? "the object's points lie below the support plane"
                                                             : "the support plane is too far below the object");
  }

  // The evaluation set of eq. 4: the s_min voxel centroids, the same at every scale so the
  // errors compare. If they exceed the capacity the voxel is doubled until they fit.
  double s_eval = s_min;
  for (;;) {
    const Status vs = ws.fine.build({ws.x, ws.n}, {ws.y, ws.n}, {ws.z, ws.n},
                                    static_cast<float>(s_eval * inv_scale), origin, &box);
    if (vs.ok()) break;
    if (vs.code() != Errc::capacity_exceeded && vs.code() != Errc::out_of_range) return unexpected(vs.error());
    s_eval *= 2.0;
  }
  // An even subsample of at most kMaxEvalPoints of them measures the error as well, for
  // less (the centroids come in scan order, so a stride spreads them over the object);
  // only those centroids are computed.
  const std::size_t voxels = ws.fine.size();
  if (voxels > capacity::kMaxEvalPoints) {
    const std::size_t m = capacity::kMaxEvalPoints;
    for (std::size_t j = 0; j < m; ++j) {
      const Vec3f c = ws.fine.centroid(j * voxels / m);
      ws.ex[j] = c.x();
      ws.ey[j] = c.y();
      ws.ez[j] = c.z();
    }
    ws.ne = m;
  } else {
    ws.ne = voxels;
    ws.fine.centroids({ws.ex, ws.ne}, {ws.ey, ws.ne}, {ws.ez, ws.ne});
  }
  if (o.count_weights && o.eval_weights && ws.ne > 0) {
    // As the scales' voxels: each centroid weighs the points it holds (mean 1), so eq. 4
    // and the scores are per point of the cloud, and a voxel holding one stray point
    // weighs as little there as in the solves.
    const std::size_t m = ws.ne;
    double total = 0.0;
    for (std::size_t j = 0; j < m; ++j) {
      ws.ew[j] = static_cast<float>(ws.fine.points_in(j * voxels / m));  // the centroids' voxels
      total += ws.ew[j];
    }
    const float inv_mean = static_cast<float>(static_cast<double>(m) / total);
    for (std::size_t j = 0; j < m; ++j) ws.ew[j] *= inv_mean;
  }
  ws.ew_used = o.count_weights && o.eval_weights;
  const PointSet eval_set{ws.ex, ws.ey, ws.ez, ws.ne, ws.ew_used ? ws.ew : nullptr};

  // The candidates that go through the scales: the keep_starts best of the three PCA
  // starts after their short solves at the first usable scale (by the start score), each
  // warm-started from scale to scale and stopped by its own eq. 4 change; the one with
  // the best score on the evaluation set wins. e0 of a candidate is its PCA start's error.
  struct Candidate {
    Vector x;
    int which = 0;
    double e_prev = kInf;
    bool done = false;
    int used = 0;
    std::size_t points_used = 0;
    lm::Termination term = lm::Termination::evaluation_failed;
    double sigma_hat = 0.0;  // radial: the mixture's sigma from its last E-step (normalised)
  };
  const int keep = std::clamp(o.keep_starts, 1, 3);
  Candidate cand[3];
  int n_cand = 0;
  Vector x = st->starts[0];
  int which = 0;
  double e_prev = kInf;

  int iterations = 0;
  lm::Termination term = lm::Termination::evaluation_failed;
  const double delta = (s_max - s_min) / o.scales;
  int used = 0;
  std::size_t points_used = 0;
  // Radial: the mixture at scale s for a candidate's sigma estimate: never below a
  // quarter of the voxel (centroids of coarse voxels sit that far off a curved surface);
  // the uniform part spread over twice the object's extent.
  auto set_mixture = [&](double s_norm, double sigma_hat) {
    const double floor = 0.25 * s_norm;
    rb.sigma = std::max(sigma_hat > 0.0 ? sigma_hat : 2.0 * floor, floor);
    const double w = o.outlier_prior;
    rb.kappa = w / (1.0 - w) * std::sqrt(2.0 * 3.141592653589793) * rb.sigma / (2.0 * st->max_extent);
  };
  double s_last = s_max;
  // The voxel set of edge s (cloud units) from the fine grid into ws.sx, ws.sy, ws.sz
  // (and its weights into ws.sw).
  auto load_set = [&](double s) -> Status {
    SQPOSE_TRY(ws.coarse.build_from(ws.fine, static_cast<float>(s * inv_scale), origin));
    ws.ns = ws.coarse.size();
    ws.coarse.centroids({ws.sx, ws.ns}, {ws.sy, ws.ns}, {ws.sz, ws.ns});
    if (o.count_weights && ws.ns > 0) {
      // Each voxel weighs as many points as it holds (normalised to mean 1), so an
      // isolated flying pixel does not weigh like a dense patch of surface.
      const double mean = static_cast<double>(ws.n) / static_cast<double>(ws.ns);
      for (std::size_t v = 0; v < ws.ns; ++v) ws.sw[v] = static_cast<float>(ws.coarse.points_in(v) / mean);
    }
    return {};
  };
  lm::Options short_lm = o.lm;
  short_lm.max_iterations = std::min(o.start_iterations, o.lm.max_iterations);
  // The short start solves on the set in ws.sx.. (voxel edge s, cloud units).
  auto solve_starts_here = [&](double s) {
    if (mixture) set_mixture(s * inv_scale, 0.0);
    return solve_starts(*st, PointSet{ws.sx, ws.sy, ws.sz, ws.ns, o.count_weights ? ws.sw : nullptr}, short_lm, rb,
                        iterations);
  };
  for (int i = 1; i <= o.scales; ++i) {
    // Scale i: s_i = s_max - (i - 1) delta, never finer than the evaluation set.
    const double s_i = std::max(s_max - (i - 1) * delta, s_eval);
    // The first usable scale starts with a short solve from each of the three PCA starts,
    // on the coarser start set when that has voxels enough: built and solved on first,
    // then this scale's own set (a start set the grid cannot build, e.g. an edge beyond
    // float, counts as too few). The start score that ranks them (which matters with
    // keep_starts < 3) is then on the coarser set too.
    StartSolves r;
    const double s_start = s_i * o.start_leaf_factor;
    const bool coarse_start = n_cand == 0 && o.start_leaf_factor > 1.0 && load_set(s_start).ok() &&
                              ws.ns >= MultiscaleOptions::kMinStartVoxels;
    if (coarse_start) r = solve_starts_here(s_start);
    if (const Status vs = load_set(s_i); !vs.ok()) return unexpected(vs.error());
    if (ws.ns < static_cast<std::size_t>(kParams)) continue;  // too coarse for this object
    const PointSet set{ws.sx, ws.sy, ws.sz, ws.ns, o.count_weights ? ws.sw : nullptr};
    s_last = s_i;
    if (n_cand == 0) {
      if (!coarse_start) r = solve_starts_here(s_i);
      for (int j = 0; j < keep; ++j) {
        const int k = r.order[j];
        if (!(r.score[k] < kInf)) break;
        Candidate& c = cand[n_cand++];
        c.x = r.x[k];
        c.which = k;
        c.term = r.term[k];
        c.e_prev = mean_algebraic(st->starts[k], eval_set);
      }
      if (n_cand == 0) continue;
    }
    bool any_left = false;
    for (int j = 0; j < n_cand; ++j) {
      Candidate& c = cand[j];
      if (c.done) continue;
      if (mixture) set_mixture(s_i * inv_scale, c.sigma_hat);
      Vector y = c.x;
      const lm::Summary sum = solve_set(set, st->lower[c.which], st->upper[c.which], y, o.lm, rb, iterations);
      if (sum.termination == lm::Termination::evaluation_failed) {
        any_left = true;
        continue;
      }
      c.x = y;
      c.term = sum.termination;
      ++c.used;
      c.points_used = ws.ns;
      if (mixture) {  // E-step: sigma^2 = posterior-weighted mean r^2
        double wpr2 = 0.0, wp = 0.0;
        radial_posterior_moments(unpack(c.x, false), set, mixture_loss(rb), wpr2, wp);
        if (wp > 0.0 && std::isfinite(wpr2)) c.sigma_hat = std::sqrt(wpr2 / wp);
      }
      const double e_i = mean_algebraic(c.x, eval_set);
      c.done = std::abs(c.e_prev - e_i) < o.tau;
      c.e_prev = e_i;
      any_left = any_left || !c.done;
    }
    if (n_cand > 1 && o.prune_ratio > 0.0) {
      // Candidates far behind the best on this scale's set stop here.
      double sc[3], best_sc = kInf;
      for (int j = 0; j < n_cand; ++j) {
        sc[j] = cand[j].used > 0 ? score(cand[j].x, set, rb) : kInf;
        best_sc = std::min(best_sc, sc[j]);
      }
      int kept = 0;
      for (int j = 0; j < n_cand; ++j)
        if (sc[j] <= o.prune_ratio * best_sc) cand[kept++] = cand[j];
      n_cand = kept;
      any_left = false;
      for (int j = 0; j < n_cand; ++j) any_left = any_left || !cand[j].done;
    }
    if (!any_left) break;
  }
  if (n_cand > 0) {
    // The winner: the best score on the evaluation set (one candidate: itself).
    int best = 0;
    if (n_cand > 1) {
      double best_score = kInf;
      double sigma_min = kInf;
      for (int j = 0; j < n_cand; ++j) sigma_min = std::min(sigma_min, cand[j].sigma_hat);
      if (mixture) set_mixture(s_last * inv_scale, sigma_min);
      for (int j = 0; j < n_cand; ++j) {
        if (cand[j].used == 0) continue;
        const double sc = score(cand[j].x, eval_set, rb);
        if (sc < best_score) {
          best_score = sc;
          best = j;
        }
      }
    }
    const Candidate& c = cand[best];
    if (c.used > 0) {
      x = c.x;
      which = c.which;
      e_prev = c.e_prev;
      used = c.used;
      points_used = c.points_used;
      term = c.term;
    }
  }
  if (used == 0) {
    // Even the finest scale had fewer voxels than parameters (a tiny object): fit the
    // evaluation set, or every point when even that is too small.
    const PointSet all{ws.x, ws.y, ws.z, ws.n};
    const PointSet& set = ws.ne >= static_cast<std::size_t>(kParams) ? eval_set : all;
    bool solved = false;
    x = best_of_starts(*st, set, o.lm, rb, iterations, term, solved, which);
    if (!solved) return unexpected(Errc::numerical_failure, "no start could be evaluated");
    used = 1;
    points_used = set.n;
    e_prev = mean_algebraic(x, eval_set);
  }
  FitResult r = finish(x, ws);
  r.error = e_prev;
  if (prior.enabled) {
    lift_onto(r.superquadric, plane);  // never below the support
    r.error = evaluation_error(r.superquadric, ws);  // of the solid returned, lifted or not
  }
  r.points_in = cloud.size();
  r.points_finite = finite;
  r.points_set_aside = st->set_aside;
  r.points_used = points_used;
  r.scales_used = used;
  r.iterations = iterations;
  r.termination = term;
  return r;
}

}  // namespace sqpose
