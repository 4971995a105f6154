// SPDX-License-Identifier: BSD-3-Clause
// A full 640x480 frame -> every object fitted, and each stage alone: depth -> points,
// support plane, clusters, fits. Two frame sets, each timed stage by stage:
//   synthetic  table scenes (2-6 objects) from the renderer, as 16-bit millimetre depth;
//   real       with the real captures present (SQPOSE_REAL_DATA_DIR): the 9 OSD scenes
//              and the PCL milk/Clorox scene (organised PCDs, so no depth conversion:
//              their stage 1 is not timed).
// Prints the per-stage table of each set and the whole frame against the 10 ms
// target and the Kinect frame period (33 ms); with --frames also each real frame alone.
//
//   build/<dir>/tests/bench/sqpose_scene_benchmark [--scenes N] [--set synthetic|real] [--frames]
//                                                  [google-benchmark flags]
//   build/<dir>/tests/bench/sqpose_scene_benchmark --once [--scenes N] [--set synthetic|real]
//
// --once runs every frame of both sets once through each stage and prints no timing: for
// `valgrind --tool=callgrind` (instruction counts by stage: callgrind_annotate --inclusive=yes,
// the functions find_table_plane, segment_objects, fit_objects), which are steady on a
// loaded machine where wall clock is not.
#include <benchmark/benchmark.h>

#include <algorithm>
#include <cstdio>
#include <cstdlib>
#include <cstring>
#include <filesystem>
#include <map>
#include <memory>
#include <string>
#include <vector>

#include "sqpose/core/scene/scene.hpp"
#include "sqpose/io/cloud_io.hpp"
#include "sqpose/synth/table_scene.hpp"

namespace {

using namespace sqpose;

struct Frame {
  std::string name;
  std::vector<std::uint16_t> mm;  ///< synthetic: depth in mm
  std::vector<Vec3f> cloud;       ///< real: the organised PCD
  int w = 0, h = 0;
  scene::Intrinsics k;
};

enum class Set { synthetic = 0, real = 1 };
std::vector<Frame> g_frames[2];
std::unique_ptr<scene::SceneWorkspace> g_ws;
std::unique_ptr<scene::SceneResult> g_res;
// SQPOSE_SCENE_KEEP_STARTS, _PRUNE_RATIO, _DENSITY_FILTER and SQPOSE_SCENE_HULL (0/1)
// override the objects' fit options, for experiments.
scene::SceneOptions make_options() {
  scene::SceneOptions o;
  if (const char* k = std::getenv("SQPOSE_SCENE_KEEP_STARTS")) o.fit.keep_starts = std::atoi(k);
  if (const char* k = std::getenv("SQPOSE_SCENE_PRUNE_RATIO")) o.fit.prune_ratio = std::atof(k);
  if (const char* k = std::getenv("SQPOSE_SCENE_DENSITY_FILTER")) o.fit.density_filter = std::atof(k);
  if (const char* k = std::getenv("SQPOSE_SCENE_HULL")) o.frame_hull = std::atoi(k) != 0;
  if (const char* k = std::getenv("SQPOSE_HULL_MIN")) o.frame_hull_min_points = std::atoi(k);
  return o;
}
const scene::SceneOptions g_opt = make_options();

scene::OrganisedCloud to_points(const Frame& f) {
  if (!f.cloud.empty()) return {PointSpan(f.cloud), f.w, f.h};
  return *scene::depth_to_points({f.mm, f.w, f.h}, f.k, g_opt, *g_ws);
}

enum class Stage { points, plane, segment, fit, all };

void run_stages_once(const Frame& f) {
  const scene::OrganisedCloud c = to_points(f);
  g_res->reset();
  auto p = scene::find_table_plane(c, g_opt, *g_ws);
  if (!p) return;
  g_res->plane = *p;
  g_res->has_plane = true;
  (void)scene::segment_objects(c, *p, g_opt, *g_ws, *g_res);
  scene::fit_objects(c, *p, g_opt, *g_ws, *g_res);
}

template <Stage kStage>
void BM_Scene(benchmark::State& state) {
  const std::vector<Frame>& frames = g_frames[state.range(0)];
  const int only = static_cast<int>(state.range(1));  // -1: every frame in turn
  std::size_t i = 0, objects = 0, runs = 0;
  for (auto _ : state) {
    const Frame& f = frames[only >= 0 ? static_cast<std::size_t>(only) : i++ % frames.size()];
    // Stages after the first need the earlier ones' output: prepare it untimed.
    if constexpr (kStage != Stage::points && kStage != Stage::all) {
      state.PauseTiming();
      const scene::OrganisedCloud c = to_points(f);
      g_res->reset();
      if constexpr (kStage != Stage::plane) {
        auto p = scene::find_table_plane(c, g_opt, *g_ws);
        g_res->plane = *p;
        if constexpr (kStage == Stage::fit) (void)scene::segment_objects(c, *p, g_opt, *g_ws, *g_res);
      }
      state.ResumeTiming();
      if constexpr (kStage == Stage::plane) benchmark::DoNotOptimize(scene::find_table_plane(c, g_opt, *g_ws));
      if constexpr (kStage == Stage::segment) benchmark::DoNotOptimize(scene::segment_objects(c, g_res->plane, g_opt, *g_ws, *g_res));
      if constexpr (kStage == Stage::fit) scene::fit_objects(c, g_res->plane, g_opt, *g_ws, *g_res);
    } else if constexpr (kStage == Stage::points) {
      benchmark::DoNotOptimize(to_points(f));
    } else {
      const scene::OrganisedCloud c = to_points(f);
      benchmark::DoNotOptimize(scene::analyse_scene(c, g_opt, *g_ws, *g_res));
    }
    objects += scene::own_objects(*g_res);  // parts are not objects
    ++runs;
  }
  state.counters["objects"] = runs ? double(objects) / double(runs) : 0.0;
}

class TableReporter : public benchmark::ConsoleReporter {
 public:
  /// Wall and CPU ms by name; with repetitions the fastest one (on a loaded machine the CPU
  /// time leaves out the time other processes held the core).
  std::map<std::string, std::pair<double, double>> ms;
  void ReportRuns(const std::vector<Run>& runs) override {
    for (const auto& r : runs) {
      if (r.run_type != Run::RT_Iteration) continue;
      const double unit = benchmark::GetTimeUnitMultiplier(r.time_unit);
      const double wall = r.GetAdjustedRealTime() / unit * 1e3, cpu = r.GetAdjustedCPUTime() / unit * 1e3;
      auto it = ms.find(r.run_name.str());
      if (it == ms.end()) {
        ms[r.run_name.str()] = {wall, cpu};
      } else {
        it->second.first = std::min(it->second.first, wall);
        it->second.second = std::min(it->second.second, cpu);
      }
    }
    ConsoleReporter::ReportRuns(runs);
  }
};

std::string shared(const std::string& rel) { return std::string(SQPOSE_SHARED_DATA) + "/" + rel; }

void load_real() {
  const char* osd[] = {"learn0", "learn33", "test0", "test16", "test20", "test31", "test36", "test40", "test50"};
  std::vector<std::string> paths;
  for (const char* f : osd) paths.push_back(shared(std::string("mosd/") + f + ".pcd"));
  paths.push_back(shared("pcl_test/milk_cartoon_all_small_clorox.pcd"));
  for (const std::string& path : paths) {
    if (!std::filesystem::exists(path)) {
      std::fprintf(stderr, "skipping the real set: %s not present\n", path.c_str());
      g_frames[1].clear();
      return;
    }
    auto c = io::read_cloud(path);
    if (!c || !c->organised()) {
      std::fprintf(stderr, "skipping %s: %s\n", path.c_str(), c ? "not organised" : c.error().context.c_str());
      continue;
    }
    Frame f;
    f.name = std::filesystem::path(path).stem().string();
    f.w = static_cast<int>(c->width);
    f.h = static_cast<int>(c->height);
    f.cloud = std::move(c->points);
    g_frames[1].push_back(std::move(f));
  }
}

const char* kStages[] = {"1_depth_to_points", "2_support_plane", "3_clusters", "4_fits", "frame"};

void register_set(Set s, int only, const std::string& suffix) {
  const long a = static_cast<long>(s);
  auto reg = [&](const char* stage, void (*fn)(benchmark::State&)) {
    benchmark::RegisterBenchmark((std::string(stage) + suffix).c_str(), fn)
        ->Args({a, only})
        ->Unit(benchmark::kMillisecond);
  };
  if (s == Set::synthetic) reg(kStages[0], BM_Scene<Stage::points>);
  reg(kStages[1], BM_Scene<Stage::plane>);
  reg(kStages[2], BM_Scene<Stage::segment>);
  reg(kStages[3], BM_Scene<Stage::fit>);
  reg(kStages[4], BM_Scene<Stage::all>);
}

}  // namespace

int main(int argc, char** argv) {
  int scenes = 8;
  bool once = false, per_frame = false;
  std::string only_set;  // "synthetic" or "real": load and run that set alone
  std::vector<char*> rest;
  for (int i = 0; i < argc; ++i) {
    if (std::strcmp(argv[i], "--scenes") == 0 && i + 1 < argc) {
      scenes = std::max(1, std::atoi(argv[++i]));
      continue;
    }
    if (std::strcmp(argv[i], "--once") == 0) {
      once = true;
      continue;
    }
    if (std::strcmp(argv[i], "--set") == 0 && i + 1 < argc) {
      only_set = argv[++i];
      continue;
    }
    if (std::strcmp(argv[i], "--frames") == 0) {
      per_frame = true;
      continue;
    }
    rest.push_back(argv[i]);
  }
  int rest_argc = static_cast<int>(rest.size());
  benchmark::Initialize(&rest_argc, rest.data());
  if (!only_set.empty() && only_set != "synthetic" && only_set != "real") {
    std::fprintf(stderr, "--set is synthetic or real\n");
    return 2;
  }
  if (only_set == "real") scenes = 0;
  if (scenes > 0) std::fprintf(stderr, "rendering %d 640x480 table scenes...\n", scenes);
  std::size_t truth_objects = 0;
  for (int s = 0; s < scenes; ++s) {
    const synth::TableScene ts = synth::make_table_scene(5000 + static_cast<std::uint64_t>(s));
    Frame f;
    f.name = "synthetic" + std::to_string(s);
    f.w = ts.frame.width;
    f.h = ts.frame.height;
    f.k = {ts.camera.fx, ts.camera.fy, ts.camera.cx, ts.camera.cy};
    f.mm.resize(ts.frame.depth.size());
    for (std::size_t i = 0; i < f.mm.size(); ++i) f.mm[i] = static_cast<std::uint16_t>(ts.frame.depth[i] * 1000.0f + 0.5f);
    truth_objects += ts.scene.objects.size();
    g_frames[0].push_back(std::move(f));
  }
  if (only_set != "synthetic") load_real();
  g_ws = std::make_unique<scene::SceneWorkspace>();
  g_res = std::make_unique<scene::SceneResult>();

  if (once) {
    for (const auto& set : g_frames)
      for (const Frame& f : set) {
        run_stages_once(f);
        std::printf("%-36s %zu objects\n", f.name.c_str(), scene::own_objects(*g_res));
      }
    return 0;
  }

  if (!g_frames[0].empty()) register_set(Set::synthetic, -1, "/synthetic");
  if (!g_frames[1].empty()) register_set(Set::real, -1, "/real");
  if (per_frame)
    for (std::size_t i = 0; i < g_frames[1].size(); ++i) register_set(Set::real, static_cast<int>(i), "/" + g_frames[1][i].name);
  TableReporter reporter;
  benchmark::RunSpecifiedBenchmarks(&reporter);

  auto table = [&](const std::string& suffix, const char* title) {
    auto get = [&](const char* stage) -> std::pair<double, double> {
      for (const auto& [name, t] : reporter.ms)
        if (name.rfind(std::string(stage) + suffix + "/", 0) == 0) return t;
      return {-1.0, -1.0};
    };
    const auto frame = get("frame");
    if (frame.first < 0) return;
    std::printf("\n%s, one core (ms, wall / CPU; the fastest repetition when repeated):\n", title);
    for (int s = 0; s < 4; ++s) {
      const auto t = get(kStages[s]);
      if (t.first >= 0) std::printf("  %-18s %7.3f / %7.3f\n", kStages[s], t.first, t.second);
    }
    std::printf("  %-18s %7.3f / %7.3f = %.2f x the 10 ms target (wall), %.2f x the 33.3 ms frame period\n",
                "whole frame", frame.first, frame.second, frame.first / 10.0, frame.first / 33.3);
  };
  char title[128];
  if (!g_frames[0].empty()) {
    std::snprintf(title, sizeof title, "synthetic 640x480 frames, %zu scenes, %.1f true objects per frame",
                g_frames[0].size(), double(truth_objects) / double(g_frames[0].size()));
    table("/synthetic", title);
  }
  if (!g_frames[1].empty()) {
    std::snprintf(title, sizeof title, "real frames (%zu: 9 OSD + milk/Clorox), on average", g_frames[1].size());
    table("/real", title);
  }
  if (per_frame)
    for (const Frame& f : g_frames[1]) table("/" + f.name, f.name.c_str());
  benchmark::Shutdown();
  return 0;
}
