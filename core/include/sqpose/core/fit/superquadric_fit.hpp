// SPDX-License-Identifier: BSD-3-Clause
// Superquadric fits of one object's points seen from one view.
//
//   fit_classic     the full-cloud fit (Solina & Bajcsy 1990): minimise
//                   sum_i ( sqrt(a1 a2 a3) (F(p_i)^e1 - 1) )^2 over every finite point,
//                   from each PCA axis as z, keeping the best: the baseline.
//   fit_multiscale  Duncan, Sarkar, Alqasemi, Dubey, "Multi-scale Superquadric Fitting for
//                   Efficient Shape and Pose Recovery of Unknown Objects", ICRA 2013: the
//                   same cost on the voxel centroids of a coarse-to-fine sequence of voxel
//                   sizes, each scale warm-started from the previous one, stopping when
//                   the error of eq. 4 changes by less than tau. By default with three
//                   additions that make it robust to flying pixels and segmentation
//                   leftovers (count weights, a Cauchy loss, a relative coarsest voxel;
//                   see MultiscaleOptions and docs/fitting.md); all three off gives the
//                   published method.
//
// Both normalise the cloud (centre and scale) before fitting, so results do not depend
// on the cloud's units or offset; voxel sizes are given in the cloud's units. Both run
// over a FitWorkspace created once (it is large: use static storage or one allocation at
// start-up) and allocate nothing. Non-finite points are skipped and counted.
#pragma once

#include <cmath>
#include <cstddef>
#include <cstdint>

#include "sqpose/core/capacity.hpp"
#include "sqpose/core/fit/silhouette.hpp"
#include "sqpose/core/fit/support_plane.hpp"
#include "sqpose/core/lm/levenberg_marquardt.hpp"
#include "sqpose/core/status.hpp"
#include "sqpose/core/superquadric/superquadric.hpp"
#include "sqpose/core/types.hpp"
#include "sqpose/core/voxel/voxel_grid.hpp"

namespace sqpose {

/// Bounds of the fit (Duncan et al. and the public codes' consensus, see docs/fitting.md).
struct FitBounds {
  double e_min = 0.1;               ///< lower bound of e1, e2 (e -> 0 overflows pow)
  double e_max = 1.0;               ///< upper bound of e1, e2 (1: convex shapes only)
  double size_min_fraction = 0.01;  ///< a_k >= this * the cloud's largest PCA extent
  /// a_k <= the cloud's extent along the principal axis a_k starts on + this * the
  /// largest extent (Duncan et al.: bbox + 1.5 cm)
  double size_margin_fraction = 0.1;
  double translation_margin = 0.25; ///< t within the cloud's box grown by this * diagonal
  /// Extents are measured between these quantiles of the points (not min and max), so a
  /// few flying pixels or segmentation leftovers do not widen the bounds.
  double extent_quantile = 0.02;
};

struct ClassicOptions {
  FitBounds bounds{};
  /// Cauchy loss scale c on the algebraic residual u = F^e1 - 1 (applied to Solina's
  /// r = sqrt(a1 a2 a3) u as c sqrt(a1 a2 a3) at the start of each solve); 0: Solina's
  /// plain least squares.
  double robust_scale = 0.0;
  lm::Options lm{};      ///< per start
};

/// A support-plane prior (not in the paper): the object stands on `plane`. The fit is
/// pulled to rest on it by one more residual, the plane gap (support_gap), weighted so
/// that a gap of delta costs `weight` times what every point lying delta off the surface
/// would; and it never ends below it (a result that passes below is lifted onto the
/// plane, its FitResult::error measured again for the lifted solid). Pass it only for
/// objects that do stand on the plane.
struct PlanePrior {
  bool enabled = false;
  SupportPlane plane{};  ///< cloud units; the normal points to the object's side
  double weight = 1.0;
};

/// The residual a multi-scale fit minimises.
enum class Residual : std::uint8_t {
  /// Solina's sqrt(a1 a2 a3) (F^e1 - 1) (Duncan et al.), under the Cauchy loss below.
  algebraic,
  /// The radial distance |q| - |q| F^(-e1/2) to the surface along the ray from the centre
  /// (a geometric residual in the cloud's units, Whaite & Ferrie 1991; EMS, Liu et al.
  /// 2022), under a Gaussian-uniform outlier mixture whose sigma is re-estimated (EM)
  /// after every scale.
  radial,
  /// The radial distance times abar^size_exponent, abar = (a1 + a2 + a3) / 3, under the
  /// Cauchy loss of robust_scale (as a distance: robust_scale abar / 2), the support
  /// plane's gap under the same loss: a geometric residual with an explicit prior towards
  /// the smallest solid that explains the view. Under the loss, nearly logarithmic at the
  /// points' residuals, the factor adds about N size_exponent log abar to the cost of N
  /// points; Solina's sqrt(a1 a2 a3) on u ~ 2 delta / |q| (|q| the distance to the centre,
  /// about abar) acts alike, implicitly, on the product of the axes. Within one solve the
  /// loss's scale and the plane's weight are fixed at the start's abar. The default of
  /// view_options() (docs/fitting.md).
  sized_radial,
};

struct MultiscaleOptions {
  double s_max = 0.03;   ///< coarsest voxel edge (cloud units; 3 cm for Kinect objects)
  double s_min = 0.005;  ///< finest voxel edge; also the evaluation set of the error
  int scales = 4;        ///< N: scale i = 1..N uses s_max - (i - 1) (s_max - s_min) / N
  /// Not in the paper (0 turns it off): s_max is at most this times the object's largest
  /// (robust) extent, and s_min at most a third of s_max, so small or far objects still
  /// get several voxels across at the coarsest scale.
  double relative_s_max = 0.1;
  double tau = 1e-3;     ///< stop when |e_(i-1) - e_i| < tau (eq. 4 error, per point)
  /// LM iterations for each of the three PCA starts at the first scale (the best start
  /// then continues with lm.max_iterations): picking a start needs no convergence.
  int start_iterations = 8;
  /// Not in the paper (1 turns it off): those short start solves run on voxels this many
  /// times the first scale's edge, when that still leaves kMinStartVoxels of them (else on
  /// the first scale's own). They only bring each start into its basin, and a 1.5 times
  /// coarser set holds less than half the voxels. The start score that ranks them (with
  /// keep_starts < 3 it picks who goes on) is then taken on the coarser set too.
  double start_leaf_factor = 1.0;
  static constexpr std::size_t kMinStartVoxels = 40;
  /// How many of the three starts go on through the scales after those short solves (not
  /// in the paper: 1); the one with the best score on the evaluation set wins. More
  /// starts escape the local minima a single-view cloud is full of, for their cost.
  int keep_starts = 1;
  /// With several candidates: after each scale, those whose score on the scale's set is
  /// above this times the best one's stop (0: none stops early).
  double prune_ratio = 0.0;
  double robust_scale = 0.005;  ///< as in ClassicOptions (not in the paper: 0 there)
  /// Weigh each voxel centroid by its point count (not in the paper, whose centroids
  /// weigh alike): voxelisation otherwise gives an isolated flying pixel the weight of a
  /// dense patch of surface.
  bool count_weights = true;
  /// With count_weights (not in the paper): the evaluation set's centroids weigh their
  /// points too, so eq. 4 (the stopping test) and the scores that rank the candidates are
  /// per point of the cloud. Unweighted, every s_min voxel counts alike, and the voxels
  /// that hold one stray return each decide, as much as dense ones, when the scales stop
  /// and which candidate wins.
  bool eval_weights = false;
  /// Not in the paper (0 turns it off): a radius-outlier filter for the start. Of the
  /// start's sample (an even subsample of at most kPcaSamples points), a point whose
  /// voxel (edge 2 s_min) and its 26 neighbours hold fewer than this times the sample
  /// points of a typical point's neighbourhood (the median over the sample) is set
  /// aside: the PCA start and the size and translation bounds do not see it. The
  /// isolated returns of stray light, dust or clutter would otherwise widen the start and
  /// the bounds; the scales still see every point, where the count weights and the
  /// robust loss bound an outlier's pull, and the silhouette has its own density
  /// threshold. A surface is dense on this scale (a voxel's neighbours share its points);
  /// an outlier is mostly alone in its 27 voxels.
  double density_filter = 0.0;
  FitBounds bounds{};
  PlanePrior support{};  ///< off by default
  Residual residual = Residual::algebraic;
  /// Radial residual: the mixture's prior share of outliers (uniform over twice the
  /// object's extent).
  double outlier_prior = 0.05;
  /// sized_radial: the size factor's exponent on the mean semi-axis (> 0).
  double size_exponent = 1.0;
  /// The one-view visual hull (silhouette.hpp): the solid is kept inside the cloud's
  /// silhouette as seen from the cloud frame's origin (a depth camera's own frame), by
  /// residuals at 72 points of its surface, weighted so that one sticking out by delta
  /// costs `silhouette_weight` times what 1/72 of the points lying delta off would. Skipped
  /// when the view does not apply (points at or behind z = 0). Do not use on clouds that
  /// are not in their camera's frame, or whose object is occluded by something in front.
  bool silhouette = false;
  double silhouette_weight = 0.1;
  /// With the silhouette: free space in front. The camera saw through the space in front
  /// of every measured point, so a surface sample of the solid inside the silhouette that
  /// lies more than free_space_margin times the median depth nearer than the points
  /// around its direction (SilhouetteField::nearest_depth) costs as a sample outside the
  /// silhouette by that excess would.
  bool free_space = false;
  double free_space_margin = 0.01;
  /// With the silhouette: directions where something stood in front of the object (the
  /// scene pipeline passes its neighbours' pixels), counted as inside the silhouette. The
  /// arrays must outlive the fit.
  OccludedDirections occluded{};
  /// Per scale. Each scale only needs to bring the next one close: looser tolerances
  /// than a single full fit, for fewer iterations at the same accuracy.
  lm::Options lm{.max_iterations = 20, .step_tolerance = 1e-3, .cost_tolerance = 1e-3};
};

/// The options of sqpose's default fit for an object cloud in its camera's frame
/// (`sqpose fit`, docs/fitting.md): the multi-scale fit of the sized radial residual with
/// the one-view visual hull.
inline MultiscaleOptions view_options() {
  MultiscaleOptions o;
  o.residual = Residual::sized_radial;
  o.robust_scale = 0.0125;
  o.silhouette = true;
  o.keep_starts = 3;
  o.prune_ratio = 1.2;
  o.density_filter = 0.05;
  o.eval_weights = true;
  return o;
}

/// The radial residual under the outlier mixture, with the visual hull (an alternative to
/// view_options(), compared with it in docs/fitting.md; not a default).
inline MultiscaleOptions geometric_options() {
  MultiscaleOptions o;
  o.residual = Residual::radial;
  o.silhouette = true;
  o.silhouette_weight = 1.0;
  o.keep_starts = 3;
  o.prune_ratio = 1.2;
  return o;
}

struct FitResult {
  Superquadric superquadric;
  /// The eq. 4 error: mean over the evaluation points of (F^e1 - 1)^2. Multi-scale: the
  /// s_min voxel centroids; classic: every finite point.
  double error = 0.0;
  std::size_t points_in = 0;       ///< points given
  std::size_t points_finite = 0;   ///< of which finite (the others were skipped)
  /// Of the start's sample (at most kPcaSamples of the finite points), those the density
  /// filter set aside as outliers (MultiscaleOptions::density_filter)
  std::size_t points_set_aside = 0;
  std::size_t points_used = 0;     ///< points in the last solve (voxels at the last scale)
  int scales_used = 0;             ///< scales run (classic: 1)
  int iterations = 0;              ///< LM iterations over all starts and scales
  lm::Termination termination = lm::Termination::max_iterations;  ///< of the last solve
};

/// Points in structure-of-arrays form: (x[i], y[i], z[i]) for i in [0, n).
template <std::size_t kCapacity>
struct PointArrays {
  float x[kCapacity];
  float y[kCapacity];
  float z[kCapacity];
  std::size_t n = 0;
};

/// Three coordinate arrays of points, lent as scratch (PointArrays' without its count).
struct CoordinateArrays {
  float* x;
  float* y;
  float* z;
};

/// Scratch memory of the fits: the normalised cloud and the voxel grids (about 6 MB at
/// the default capacities; pinned by the static_assert below).
struct FitWorkspace {
  PointArrays<capacity::kMaxCloudPoints> cloud;  ///< the finite points, normalised
  VoxelGrid fine;    ///< the evaluation set's voxels, which the scales' grids are built from
  VoxelGrid coarse;  ///< the current scale's voxels
  PointArrays<capacity::kMaxVoxels> eval;       ///< the evaluation set: s_min voxel centroids
  PointArrays<capacity::kMaxVoxels> scale_set;  ///< the current scale's voxel centroids
  Vec3d offset = Vec3d::Zero();  ///< normalised = (p - offset) / scale
  double scale = 1.0;
  Vec3d box_lo = Vec3d::Zero();  ///< the normalised cloud's bounding box
  Vec3d box_hi = Vec3d::Zero();
  /// The robust extents' subsample: the points along the PCA axes (rows 0..2) and the
  /// world axes (rows 3..5).
  float quantile_sample[6][capacity::kQuantileSamples];
  float scale_weight[capacity::kMaxVoxels];  ///< the scale set's weights (point counts, mean 1)
  float eval_weight[capacity::kMaxVoxels];   ///< the evaluation set's weights
  bool eval_weighted = false;                ///< ...when the errors weigh its centroids
  std::uint32_t density[capacity::kMaxVoxels];  ///< neighbourhood counts (density_filter)
  SilhouetteField silhouette;      ///< the cloud's silhouette (MultiscaleOptions::silhouette)

  // The set-up's scratch, in buffers that only a later step fills (in order: the cloud,
  // the starts, the plane check, the evaluation set, the scales).
  /// The start's sample (at most kPcaSamples points): the scale set's coordinates.
  CoordinateArrays start_sample() { return {scale_set.x, scale_set.y, scale_set.z}; }
  /// The density filter's grid of the start's sample: the evaluation set's grid.
  VoxelGrid& density_grid() { return fine; }
  /// The density filter's neighbourhood count of each sample point: the scale weights.
  float* sample_counts() { return scale_weight; }
  /// The density filter's copy of those counts, for their median: the evaluation set's x.
  float* sample_counts_copy() { return eval.x; }
  /// The plane check's heights of the cloud's subsample: the first quantile sample row.
  float* plane_heights() { return quantile_sample[0]; }
};

static_assert(sizeof(FitWorkspace) < 8u * 1024u * 1024u, "FitWorkspace grew: update the docs");

/// True when every number of the result is finite (the fits guarantee it; callers that
/// put a result on the wire check it anyway).
inline bool is_finite(const FitResult& r) {
  const Superquadric& s = r.superquadric;
  return s.a.allFinite() && std::isfinite(s.e1) && std::isfinite(s.e2) && s.R.allFinite() &&
         s.t.allFinite() && std::isfinite(r.error);
}

/// The full-cloud (Solina) fit: the baseline.
/// \return Errc::invalid_argument for invalid FitBounds (checked first),
///   Errc::too_few_points when fewer than 11 finite points remain,
///   Errc::capacity_exceeded above capacity::kMaxCloudPoints, Errc::degenerate for
///   coincident or collinear points, Errc::numerical_failure if no start could be solved.
///   A planar cloud gives a valid thin solid. The result never contains NaN.
Result<FitResult> fit_classic(PointSpan cloud, const ClassicOptions& options, FitWorkspace& ws);

/// The multi-scale fit of Duncan et al. Same errors as fit_classic, plus
/// Errc::invalid_argument for s_min <= 0, s_max < s_min, scales < 1 or > kMaxScales,
/// tau < 0, a density_filter outside [0, 1], a start_leaf_factor below 1 or not finite, a
/// size_exponent (sized_radial) or outlier prior (radial) out of its range, a negative or
/// non-finite silhouette weight or free-space margin, or an enabled support prior with a
/// zero or non-finite normal, non-finite d or a negative weight: the options are checked
/// before any work, so these come before the cloud's errors. Also Errc::invalid_argument
/// for a support plane that is not under the cloud (its lowest points, the 2 % quantile
/// of the heights, more than a quarter of the object's largest extent below the plane or
/// more than one extent above it).
Result<FitResult> fit_multiscale(PointSpan cloud, const MultiscaleOptions& options, FitWorkspace& ws);

/// The eq. 4 error of `sq` over the finite points: mean (F^e1 - 1)^2. Uses the fits'
/// kernel (float); for tests and reporting. Allocation: none.
double algebraic_error(const Superquadric& sq, PointSpan cloud);

/// The eq. 4 error of `sq` (given in cloud units) on the evaluation set of the last fit
/// over `ws`, when that was a fit_multiscale that got as far as building it: what that
/// fit's FitResult::error measures, for another solid (the scene moves fitted solids onto
/// the table). NaN when `ws` holds no evaluation set (no fit yet, the last one a
/// fit_classic, or a fit_multiscale that failed before its scales).
/// Allocation: none.
double evaluation_error(const Superquadric& sq, const FitWorkspace& ws);

}  // namespace sqpose
