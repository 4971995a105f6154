// SPDX-License-Identifier: BSD-3-Clause
// The accuracy benchmark: every fit on the same synthetic Kinect-like objects
// (the standard set: varied shape, size, distance and pose, flying pixels, shadows,
// quantisation, imperfect segmentation), once as rendered ("clean") and once with 5 %
// uniform outliers in the cloud's enlarged box, each without and with the table as a
// support plane. Prints, per fit and variant: median centroid error, median principal-axis
// error, median volume IoU, the fraction of objects with IoU >= 0.5, how many fitted solids
// pass more than 1 mm below the table, and the mean time per fit (one core, this run).
//
//   build/release/tests/bench/sqpose_accuracy_benchmark [--objects N] [--seed S]
//       [--methods view,multiscale,geometric,radial,paper,classic] [--worst K]
//   (SQPOSE_SILHOUETTE_WEIGHT, _KEEP_STARTS, _PRUNE_RATIO, _ROBUST_SCALE, _START_ITERATIONS,
//   _DENSITY_FILTER, _SMIN, _SCALES and _EVAL_WEIGHTS (0/1) override those options, for
//   experiments)
//
// Tests assert accuracy (tests/accuracy); this prints it, with time, side by side.
#include <algorithm>
#include <chrono>
#include <cstdio>
#include <cstdlib>
#include <cstring>
#include <memory>
#include <string>
#include <vector>

#include "sqpose/core/fit/superquadric_fit.hpp"
#include "sqpose/synth/metrics.hpp"
#include "sqpose/synth/sample.hpp"

namespace {

using namespace sqpose;
using Clock = std::chrono::steady_clock;

struct Variant {
  const char* name;
  double outliers;
  bool plane;
};

struct Row {
  eval::Summary summary;
  int below = 0;
  int failed = 0;
  double ms = 0;
  std::vector<std::pair<double, std::uint64_t>> worst;  // (IoU, seed)
};

Result<FitResult> run(const std::string& method, const synth::ObjectSample& s, bool plane, FitWorkspace& ws) {
  PlanePrior prior;
  if (plane) {
    prior.enabled = true;
    prior.plane = {s.table.n, s.table.d};
  }
  if (method == "classic") return fit_classic(s.points, ClassicOptions{}, ws);
  MultiscaleOptions o;
  if (method == "paper") {
    o.robust_scale = 0.0;
    o.count_weights = false;
    o.relative_s_max = 0.0;
  }
  if (method == "view") o = view_options();  // sqpose fit's default: with the visual hull
  if (method == "radial") o.residual = Residual::radial;  // the radial residual alone
  if (method == "geometric") o = geometric_options();  // radial + mixture + visual hull
  if (method == "view-algebraic") {  // the view fit with Solina's residual (the default before)
    o = view_options();
    o.residual = Residual::algebraic;
    o.robust_scale = 0.005;
  }
  o.support = prior;
  if (const char* w = std::getenv("SQPOSE_SIZE_EXPONENT")) o.size_exponent = std::atof(w);
  if (const char* w = std::getenv("SQPOSE_FREE_SPACE")) o.free_space = std::atoi(w) != 0;
  if (const char* w = std::getenv("SQPOSE_FREE_SPACE_MARGIN")) o.free_space_margin = std::atof(w);
  if (const char* w = std::getenv("SQPOSE_SILHOUETTE_WEIGHT")) o.silhouette_weight = std::atof(w);
  if (const char* k = std::getenv("SQPOSE_KEEP_STARTS")) o.keep_starts = std::atoi(k);
  if (const char* k = std::getenv("SQPOSE_PRUNE_RATIO")) o.prune_ratio = std::atof(k);
  if (const char* k = std::getenv("SQPOSE_ROBUST_SCALE")) o.robust_scale = std::atof(k);
  if (const char* k = std::getenv("SQPOSE_START_ITERATIONS")) o.start_iterations = std::atoi(k);
  if (const char* k = std::getenv("SQPOSE_DENSITY_FILTER")) o.density_filter = std::atof(k);
  if (const char* k = std::getenv("SQPOSE_SMIN")) o.s_min = std::atof(k);
  if (const char* k = std::getenv("SQPOSE_SCALES")) o.scales = std::atoi(k);
  if (const char* k = std::getenv("SQPOSE_EVAL_WEIGHTS")) o.eval_weights = std::atoi(k) != 0;
  return fit_multiscale(s.points, o, ws);
}

}  // namespace

int main(int argc, char** argv) {
  int objects = 120;
  std::uint64_t seed = 808;
  int worst_k = 0;
  std::string methods = "view,multiscale,geometric,radial,paper,classic";
  for (int i = 1; i < argc; ++i) {
    const std::string a = argv[i];
    if (a == "--objects" && i + 1 < argc) objects = std::atoi(argv[++i]);
    else if (a == "--seed" && i + 1 < argc) seed = std::strtoull(argv[++i], nullptr, 10);
    else if (a == "--methods" && i + 1 < argc) methods = argv[++i];
    else if (a == "--worst" && i + 1 < argc) worst_k = std::atoi(argv[++i]);
    else {
      std::fprintf(stderr, "usage: %s [--objects N] [--seed S] [--methods a,b,...] [--worst K]\n", argv[0]);
      return 2;
    }
  }
  const std::vector<synth::ObjectSample> clean = synth::make_object_set(objects, seed);
  std::vector<synth::ObjectSample> noisy = clean;
  for (auto& s : noisy) synth::add_uniform_outliers(s, 0.05, s.seed);
  auto ws = std::make_unique<FitWorkspace>();

  std::vector<std::string> names;
  for (std::size_t p = 0; p <= methods.size();) {
    const std::size_t q = std::min(methods.find(',', p), methods.size());
    if (q > p) names.push_back(methods.substr(p, q - p));
    p = q + 1;
  }
  const Variant variants[] = {{"clean", 0.0, false}, {"clean+plane", 0.0, true},
                              {"5% outliers", 0.05, false}, {"5% outl.+plane", 0.05, true}};
  double points = 0;
  for (const auto& s : clean) points += static_cast<double>(s.points.size());
  std::printf("%d objects (seed %llu), %.0f points on average; one core, this run\n", objects,
              static_cast<unsigned long long>(seed), points / objects);
  std::printf("%-11s %-15s | %9s %9s %6s %7s | %5s %4s | %9s\n", "fit", "variant", "centroid", "axis", "IoU",
              "IoU>=.5", "below", "fail", "ms/fit");
  for (const std::string& m : names) {
    for (const Variant& v : variants) {
      if (v.plane && (m == "classic" || m == "paper")) continue;  // no prior in those
      const auto& set = v.outliers > 0 ? noisy : clean;
      Row row;
      std::vector<eval::ObjectError> errors;
      double total_ms = 0;
      for (const auto& s : set) {
        const auto t0 = Clock::now();
        auto r = run(m, s, v.plane, *ws);
        total_ms += std::chrono::duration<double, std::milli>(Clock::now() - t0).count();
        if (!r) {
          ++row.failed;
          errors.push_back({1.0, 90.0, 0.0});
          row.worst.push_back({-1.0, s.seed});
          continue;
        }
        const eval::ObjectError e = eval::evaluate(r->superquadric, s.truth);
        errors.push_back(e);
        row.worst.push_back({e.iou, s.seed});
        // Height of the solid's lowest point above the table: d - max over the solid of -n.p.
        const double bottom = s.table.d - r->superquadric.support(-s.table.n);
        if (bottom < -1e-3) ++row.below;
      }
      row.summary = eval::summarise(errors);
      row.ms = total_ms / static_cast<double>(set.size());
      std::printf("%-11s %-15s | %6.2f mm %6.3f deg %6.3f %6.1f %% | %5d %4d | %9.3f\n", m.c_str(), v.name,
                  row.summary.median_centroid_mm, row.summary.median_axis_deg, row.summary.median_iou,
                  100.0 * row.summary.frac_iou_ge_05, row.below, row.failed, row.ms);
      if (worst_k > 0) {
        std::sort(row.worst.begin(), row.worst.end());
        std::printf("    worst:");
        for (int k = 0; k < worst_k && k < static_cast<int>(row.worst.size()); ++k)
          std::printf(" %llu(%.2f)", static_cast<unsigned long long>(row.worst[k].second), row.worst[k].first);
        std::printf("\n");
      }
      std::fflush(stdout);
    }
  }
  return 0;
}
