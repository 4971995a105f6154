// SPDX-License-Identifier: BSD-3-Clause
// Multi-scale (Duncan et al. 2013) against the classic full-cloud fit on the same
// Kinect-like clouds of ~1.5k, ~15k and ~80k points: time per fit, their ratio, points
// used, and both fits' accuracy against the ground truth, in one run; and sqpose fit's
// default (view) on the same clouds.
//
//   build/release/tests/bench/sqpose_fit_benchmark [--clouds N] [--paired-rounds R]
//       [google-benchmark flags]
//   (e.g. --benchmark_repetitions=5: the table then shows each fit's fastest repetition;
//   after the table, R rounds (default 5, 0: none) time the multi-scale and the classic
//   fit back to back and print the rounds' ratios)
#include <benchmark/benchmark.h>

#include <algorithm>
#include <chrono>
#include <cstdio>
#include <cstring>
#include <map>
#include <memory>
#include <string>
#include <vector>

#include "sqpose/core/fit/superquadric_fit.hpp"
#include "sqpose/synth/metrics.hpp"
#include "sqpose/synth/sample.hpp"

namespace {

using namespace sqpose;

struct CloudClass {
  const char* name;
  std::vector<synth::ObjectSample> samples;
  double mean_points = 0;
};

std::vector<CloudClass> g_classes;
std::unique_ptr<FitWorkspace> g_ws;

void make_classes(int per_class) {
  CloudClass small{"~1.5k", {}}, medium{"~15k", {}}, large{"~80k", {}};
  synth::SampleOptions o;
  o.min_points = 1200;
  o.max_points = 1800;
  small.samples = synth::make_object_set(per_class, 101, o);
  o.min_points = 12000;
  o.max_points = 18000;
  medium.samples = synth::make_object_set(per_class, 202, o);
  // The standard set has no objects this big: large boxes/cylinders close to the camera.
  synth::SampleOptions big;
  big.max_points = 400000;
  big.min_points = 0;
  for (int i = 0; i < per_class; ++i) {
    synth::SampleSpec sp;
    sp.semi_axes = Vec3d(0.136, 0.17, 0.27) * (1.0 + 0.05 * (i % 3));
    sp.e1 = 0.2 + 0.1 * (i % 4);
    sp.e2 = 0.5 + 0.1 * (i % 5);
    sp.distance = 0.8;
    sp.yaw = 0.4 * i;
    large.samples.push_back(synth::render_sample(sp, 300 + i, big).sample);
  }
  for (CloudClass* c : {&small, &medium, &large}) {
    double total = 0;
    for (const auto& s : c->samples) total += static_cast<double>(s.points.size());
    c->mean_points = total / static_cast<double>(c->samples.size());
    g_classes.push_back(std::move(*c));
  }
}

enum class Method { view, multiscale, paper, classic };

Result<FitResult> run(Method m, PointSpan points) {
  if (m == Method::classic) return fit_classic(points, ClassicOptions{}, *g_ws);
  MultiscaleOptions o = m == Method::view ? view_options() : MultiscaleOptions{};
  if (m == Method::paper) {  // Duncan et al. as published
    o.robust_scale = 0.0;
    o.count_weights = false;
    o.relative_s_max = 0.0;
  }
  return fit_multiscale(points, o, *g_ws);
}

/// Fits every cloud of the class once per iteration batch (round-robin) and reports
/// accuracy counters over the class.
template <Method kMethod>
void BM_Fit(benchmark::State& state) {
  const CloudClass& c = g_classes[static_cast<std::size_t>(state.range(0))];
  std::size_t i = 0;
  double used = 0;
  std::size_t fits = 0;
  for (auto _ : state) {
    const auto& s = c.samples[i++ % c.samples.size()];
    auto r = run(kMethod, s.points);
    benchmark::DoNotOptimize(r);
    if (r) {
      used += static_cast<double>(r->points_used);
      ++fits;
    }
  }
  // Accuracy over every cloud of the class (outside the timed loop).
  std::vector<eval::ObjectError> errors;
  for (const auto& s : c.samples) {
    auto r = run(kMethod, s.points);
    if (r) errors.push_back(eval::evaluate(r->superquadric, s.truth));
  }
  const eval::Summary sum = eval::summarise(errors);
  state.counters["points_in"] = c.mean_points;
  state.counters["points_used"] = fits ? used / static_cast<double>(fits) : 0;
  state.counters["centroid_mm"] = sum.median_centroid_mm;
  state.counters["axis_deg"] = sum.median_axis_deg;
  state.counters["iou"] = sum.median_iou;
  state.SetLabel(c.name);
}

/// Mean time per fit of `m` over every cloud of the class, in ms, over at least `min_ms`
/// (whole passes over the clouds).
double time_pass(Method m, const CloudClass& c, double min_ms) {
  using Clock = std::chrono::steady_clock;
  const auto t0 = Clock::now();
  std::size_t fits = 0;
  double ms = 0.0;
  do {
    for (const auto& s : c.samples) {
      auto r = run(m, s.points);
      benchmark::DoNotOptimize(r);
      ++fits;
    }
    ms = std::chrono::duration<double, std::milli>(Clock::now() - t0).count();
  } while (ms < min_ms);
  return ms / static_cast<double>(fits);
}

/// The ratio measured in pairs: each round times the multi-scale fit, then the classic
/// fit, on the same clouds back to back, so a host that slows down or speeds up between
/// two benchmarks moves both; prints the rounds' median, lowest and highest ratio.
void paired_ratios(int rounds) {
  if (rounds <= 0) return;
  std::printf("\npaired rounds (multi-scale then classic on the same clouds, back to back), %d rounds\n", rounds);
  std::printf("%-6s | %10s %10s | %7s %7s %7s | %7s\n", "cloud", "multiscale", "classic", "median", "lowest",
              "highest", "fastest");
  for (const CloudClass& c : g_classes) {
    std::vector<double> ratio, tm, tc;
    for (int r = 0; r < rounds; ++r) {
      tm.push_back(time_pass(Method::multiscale, c, 50.0));
      tc.push_back(time_pass(Method::classic, c, 0.0));
      ratio.push_back(tc.back() / tm.back());
    }
    auto median = [](std::vector<double> v) {
      std::sort(v.begin(), v.end());
      const std::size_t h = v.size() / 2;
      return v.size() % 2 ? v[h] : 0.5 * (v[h - 1] + v[h]);
    };
    std::printf("%-6s | %7.3f ms %7.2f ms | %6.1fx %6.1fx %6.1fx | %6.1fx\n", c.name, median(tm), median(tc),
                median(ratio), *std::min_element(ratio.begin(), ratio.end()),
                *std::max_element(ratio.begin(), ratio.end()),
                *std::min_element(tc.begin(), tc.end()) / *std::min_element(tm.begin(), tm.end()));
  }
  std::printf("time = median over the rounds of the mean per fit; ratio per round = classic / multiscale;"
              " fastest = fastest classic round / fastest multiscale round\n");
}

/// Keeps each run's time and counters for the closing table.
class TableReporter : public benchmark::ConsoleReporter {
 public:
  struct Row {
    double ms = 0;
    std::map<std::string, double> counters;
  };
  std::map<std::string, Row> rows;
  /// With --benchmark_repetitions the table keeps each benchmark's fastest repetition
  /// (on a loaded machine the minimum is the least disturbed estimate).
  void ReportRuns(const std::vector<Run>& runs) override {
    for (const auto& r : runs) {
      if (r.run_type == Run::RT_Aggregate) continue;
      std::string name = r.benchmark_name();
      if (const auto cut = name.find("/repeats:"); cut != std::string::npos) name.resize(cut);
      Row row;
      row.ms = r.GetAdjustedRealTime() / benchmark::GetTimeUnitMultiplier(r.time_unit) * 1e3;
      for (const auto& [k, v] : r.counters) row.counters[k] = v.value;
      const auto it = rows.find(name);
      if (it == rows.end() || row.ms < it->second.ms) rows[name] = row;
    }
    ConsoleReporter::ReportRuns(runs);
  }
};

}  // namespace

BENCHMARK(BM_Fit<Method::view>)->Name("view")->DenseRange(0, 2)->Unit(benchmark::kMillisecond);
BENCHMARK(BM_Fit<Method::multiscale>)->Name("multiscale")->DenseRange(0, 2)->Unit(benchmark::kMillisecond);
BENCHMARK(BM_Fit<Method::paper>)->Name("paper")->DenseRange(0, 2)->Unit(benchmark::kMillisecond);
BENCHMARK(BM_Fit<Method::classic>)->Name("classic")->DenseRange(0, 2)->Unit(benchmark::kMillisecond);

int main(int argc, char** argv) {
  int per_class = 10;
  int rounds = 5;
  std::vector<char*> rest;
  for (int i = 0; i < argc; ++i) {
    if (std::strcmp(argv[i], "--clouds") == 0 && i + 1 < argc) {
      per_class = std::max(1, std::atoi(argv[++i]));
      continue;
    }
    if (std::strcmp(argv[i], "--paired-rounds") == 0 && i + 1 < argc) {
      rounds = std::max(0, std::atoi(argv[++i]));
      continue;
    }
    rest.push_back(argv[i]);
  }
  int rest_argc = static_cast<int>(rest.size());
  benchmark::Initialize(&rest_argc, rest.data());
  std::fprintf(stderr, "rendering %d Kinect-like clouds per class...\n", per_class);
  make_classes(per_class);
  g_ws = std::make_unique<FitWorkspace>();
  TableReporter reporter;
  benchmark::RunSpecifiedBenchmarks(&reporter);

  std::printf("\nsame clouds, one core; accuracy = median centroid error / principal-axis error /"
              " volume IoU vs. ground truth\n");
  std::printf("%-6s %7s | %10s %10s %10s %7s | %6s | %-24s | %-24s | %-24s\n", "cloud", "points",
              "multiscale", "paper", "classic", "ratio", "used", "multiscale (default)",
              "paper (Duncan et al.)", "classic (Solina)");
  auto acc = [](const TableReporter::Row& r) {
    char b[64];
    std::snprintf(b, sizeof b, "%.1f mm %.2f deg %.2f", r.counters.at("centroid_mm"),
                  r.counters.at("axis_deg"), r.counters.at("iou"));
    return std::string(b);
  };
  for (int k = 0; k < 3; ++k) {
    const std::string m = "multiscale/" + std::to_string(k), p = "paper/" + std::to_string(k),
                      c = "classic/" + std::to_string(k);
    if (!reporter.rows.count(m) || !reporter.rows.count(p) || !reporter.rows.count(c)) continue;
    const auto& rm = reporter.rows[m];
    const auto& rp = reporter.rows[p];
    const auto& rc = reporter.rows[c];
    std::printf("%-6s %7.0f | %7.3f ms %7.3f ms %7.2f ms %6.1fx | %6.0f | %-24s | %-24s | %-24s\n",
                g_classes[static_cast<std::size_t>(k)].name, rm.counters.at("points_in"), rm.ms, rp.ms,
                rc.ms, rc.ms / rm.ms, rm.counters.at("points_used"), acc(rm).c_str(), acc(rp).c_str(),
                acc(rc).c_str());
  }
  std::printf("ratio = classic / multiscale time; used = points in the multiscale fit's last solve;"
              " time = mean per fit (the fastest repetition when repeated)\n");
  std::printf("\nsqpose fit's default (view: the sized radial residual, multi-scale, the one-view visual hull, three starts)\n");
  std::printf("%-6s %7s | %10s %7s | %-24s\n", "cloud", "points", "view", "ratio", "view accuracy");
  for (int k = 0; k < 3; ++k) {
    const std::string v = "view/" + std::to_string(k), c = "classic/" + std::to_string(k);
    if (!reporter.rows.count(v) || !reporter.rows.count(c)) continue;
    const auto& rv = reporter.rows[v];
    std::printf("%-6s %7.0f | %7.3f ms %6.1fx | %-24s\n", g_classes[static_cast<std::size_t>(k)].name,
                rv.counters.at("points_in"), rv.ms, reporter.rows[c].ms / rv.ms, acc(rv).c_str());
  }
  std::printf("ratio = classic / view time\n");
  paired_ratios(rounds);
  benchmark::Shutdown();
  return 0;
}
