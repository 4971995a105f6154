// SPDX-License-Identifier: BSD-3-Clause
// A full 640x480 frame -> every object fitted, and each stage alone: depth -> points,
// support plane, clusters, fits. Frames: synthetic table scenes (2-6 objects) from the
// renderer, as 16-bit millimetre depth; with ../shared present also the OSD test0 scene
// (organised PCD, so no depth conversion). Prints the per-stage table and the whole
// frame against the 10 ms target and the Kinect frame period (33 ms).
//
//   build/scene-rel/tests/bench/sqpose_scene_benchmark [--scenes N] [google-benchmark flags]
#include <benchmark/benchmark.h>

#include <cstdio>
#include <cstring>
#include <filesystem>
#include <map>
#include <memory>
#include <string>
#include <vector>

#include "sqpose/core/scene/scene.hpp"
#include "sqpose/synth/table_scene.hpp"

namespace {

using namespace sqpose;

struct Frame {
  std::vector<std::uint16_t> mm;
  int w = 0, h = 0;
  scene::Intrinsics k;
  std::size_t objects = 0;
};

std::vector<Frame> g_frames;
std::unique_ptr<scene::SceneWorkspace> g_ws;
std::unique_ptr<scene::SceneResult> g_res;
const scene::SceneOptions g_opt;

scene::OrganisedCloud to_points(const Frame& f) {
  return *scene::depth_to_points({f.mm, f.w, f.h}, f.k, g_opt, *g_ws);
}

enum class Stage { points, plane, segment, fit, all };

template <Stage kStage>
void BM_Scene(benchmark::State& state) {
  std::size_t i = 0, objects = 0, frames = 0;
  for (auto _ : state) {
    const Frame& f = g_frames[i++ % g_frames.size()];
    // Stages after the first need the earlier ones' output: prepare it untimed.
    if constexpr (kStage != Stage::points && kStage != Stage::all) {
      state.PauseTiming();
      const scene::OrganisedCloud c = to_points(f);
      g_res->reset();
      if constexpr (kStage != Stage::plane) {
        auto p = scene::find_support_plane(c, g_opt, *g_ws);
        g_res->plane = *p;
        if constexpr (kStage == Stage::fit) (void)scene::segment_objects(c, *p, g_opt, *g_ws, *g_res);
      }
      state.ResumeTiming();
      if constexpr (kStage == Stage::plane) benchmark::DoNotOptimize(scene::find_support_plane(c, g_opt, *g_ws));
      if constexpr (kStage == Stage::segment) benchmark::DoNotOptimize(scene::segment_objects(c, g_res->plane, g_opt, *g_ws, *g_res));
      if constexpr (kStage == Stage::fit) scene::fit_objects(g_res->plane, g_opt, *g_ws, *g_res);
    } else if constexpr (kStage == Stage::points) {
      benchmark::DoNotOptimize(to_points(f));
    } else {
      const scene::OrganisedCloud c = to_points(f);
      benchmark::DoNotOptimize(scene::analyse_scene(c, g_opt, *g_ws, *g_res));
    }
    objects += g_res->objects.size();
    ++frames;
  }
  state.counters["objects"] = frames ? double(objects) / double(frames) : 0.0;
}

class TableReporter : public benchmark::ConsoleReporter {
 public:
  std::map<std::string, double> ms;
  void ReportRuns(const std::vector<Run>& runs) override {
    for (const auto& r : runs)
      ms[r.benchmark_name()] = r.GetAdjustedRealTime() / benchmark::GetTimeUnitMultiplier(r.time_unit) * 1e3;
    ConsoleReporter::ReportRuns(runs);
  }
};

}  // namespace

BENCHMARK(BM_Scene<Stage::points>)->Name("1_depth_to_points")->Unit(benchmark::kMillisecond);
BENCHMARK(BM_Scene<Stage::plane>)->Name("2_support_plane")->Unit(benchmark::kMillisecond);
BENCHMARK(BM_Scene<Stage::segment>)->Name("3_clusters")->Unit(benchmark::kMillisecond);
BENCHMARK(BM_Scene<Stage::fit>)->Name("4_fits")->Unit(benchmark::kMillisecond);
BENCHMARK(BM_Scene<Stage::all>)->Name("frame")->Unit(benchmark::kMillisecond);

int main(int argc, char** argv) {
  int scenes = 8;
  std::vector<char*> rest;
  for (int i = 0; i < argc; ++i) {
    if (std::strcmp(argv[i], "--scenes") == 0 && i + 1 < argc) {
      scenes = std::max(1, std::atoi(argv[++i]));
      continue;
    }
    rest.push_back(argv[i]);
  }
  int rest_argc = static_cast<int>(rest.size());
  benchmark::Initialize(&rest_argc, rest.data());
  std::fprintf(stderr, "rendering %d 640x480 table scenes...\n", scenes);
  std::size_t total_objects = 0;
  for (int s = 0; s < scenes; ++s) {
    const synth::TableScene ts = synth::make_table_scene(5000 + static_cast<std::uint64_t>(s));
    Frame f;
    f.w = ts.frame.width;
    f.h = ts.frame.height;
    f.k = {ts.camera.fx, ts.camera.fy, ts.camera.cx, ts.camera.cy};
    f.mm.resize(ts.frame.depth.size());
    for (std::size_t i = 0; i < f.mm.size(); ++i) f.mm[i] = static_cast<std::uint16_t>(ts.frame.depth[i] * 1000.0f + 0.5f);
    f.objects = ts.scene.objects.size();
    total_objects += f.objects;
    g_frames.push_back(std::move(f));
  }
  g_ws = std::make_unique<scene::SceneWorkspace>();
  g_res = std::make_unique<scene::SceneResult>();
  TableReporter reporter;
  benchmark::RunSpecifiedBenchmarks(&reporter);
  const double frame = reporter.ms["frame"];
  std::printf("\n640x480 frames, %zu scenes, %.1f objects per frame on average, one core:\n", g_frames.size(),
              double(total_objects) / double(g_frames.size()));
  for (const char* s : {"1_depth_to_points", "2_support_plane", "3_clusters", "4_fits"})
    std::printf("  %-18s %7.3f ms\n", s, reporter.ms[s]);
  std::printf("  %-18s %7.3f ms = %.2f x the 10 ms target, %.2f x the 33.3 ms frame period\n", "whole frame", frame,
              frame / 10.0, frame / 33.3);
  benchmark::Shutdown();
  return 0;
}
