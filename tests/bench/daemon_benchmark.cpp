// SPDX-License-Identifier: BSD-3-Clause
// Request -> committed result latency of sqposed on the simulated board, split by stage.
// The simulated board runs on simulated time, so the latency is put together from its two
// parts: the wait for the first depth frame captured after the ack (simulated: the request
// lands at a random phase of the 29.97 Hz frame clock), plus the analysis of that frame
// measured here in wall time, stage by stage (convert, plane, segment, fit, select, send).
// The budget is one frame period + 10 ms; the run prints both and their ratio.
//
//   build/release/tests/bench/sqpose_daemon_benchmark [--benchmark_min_time=2s]
#include <benchmark/benchmark.h>

#include <algorithm>
#include <cstdio>
#include <memory>
#include <random>
#include <vector>

#include "sqpose/sim/sim_board.hpp"

namespace {

using namespace sqpose;
using namespace sqpose::app;

void BM_LocateToCommit(benchmark::State& state) {
  sim::SimOptions o;
  o.table_scene = state.range(0) != 0;
  o.seed = 5;
  sim::SimBoard b(o);
  if (!b.start().ok()) {
    state.SkipWithError("daemon did not start");
    return;
  }
  b.run_for(250);
  std::mt19937 rng(1);
  std::uniform_int_distribution<int> phase(0, 33);
  double ack = 0, wait = 0, conv = 0, plane = 0, seg = 0, fit = 0, sel = 0, send = 0, total_max = 0, total = 0;
  std::vector<double> totals;
  long n = 0;
  for (auto _ : state) {
    state.PauseTiming();
    b.run_for(phase(rng));  // a random phase of the frame clock
    b.arm().clear();
    state.ResumeTiming();
    const std::uint8_t id = b.arm().request(protocol::Command::locate, protocol::FrameSel::robot_base);
    const hal::MonoNs t0 = b.clock().now_ns();
    b.run_for(2);  // the request reaches the daemon
    if (!b.run_until([&] { return !b.arm().results().empty() || !b.daemon().request_running(); }, 1000) ||
        (b.run_for(1), b.arm().results().empty())) {
      state.SkipWithError("no committed result");
      return;
    }
    const auto& r = b.arm().results().front();
    const auto* a = b.arm().first_echo(id, t0);
    const StageTimes& st = b.daemon().last_stage_times();
    // Simulated: ack, and request -> capture of the frame used. The commit's own time on
    // the simulated clock is the capture + 1 ms tick (analysis takes no simulated time).
    const double w = static_cast<double>(r.capture_ns - t0) * 1e-6;
    ack += a ? static_cast<double>(a->at_ns - t0) * 1e-6 : 0;
    wait += w;
    conv += st.convert_ms;
    plane += st.plane_ms;
    seg += st.segment_ms;
    fit += st.fit_ms;
    sel += st.select_ms;
    send += st.send_ms;
    const double t = std::max(0.0, w) + st.total_ms();
    totals.push_back(t);
    total += t;
    total_max = std::max(total_max, t);
    ++n;
  }
  if (n == 0) return;
  const double k = 1.0 / static_cast<double>(n);
  std::sort(totals.begin(), totals.end());
  const double budget = sim::SimDepthSource::kPeriodNs * 1e-6 + 10.0;
  state.counters["ack_ms"] = ack * k;
  state.counters["wait_frame_ms"] = wait * k;
  state.counters["convert_ms"] = conv * k;
  state.counters["plane_ms"] = plane * k;
  state.counters["segment_ms"] = seg * k;
  state.counters["fit_ms"] = fit * k;
  state.counters["select_ms"] = sel * k;
  state.counters["send_ms"] = send * k;
  state.counters["latency_mean_ms"] = total * k;
  state.counters["latency_p95_ms"] = totals[static_cast<std::size_t>(0.95 * static_cast<double>(totals.size() - 1))];
  state.counters["latency_max_ms"] = total_max;
  state.counters["budget_ms"] = budget;
  state.counters["max_over_budget"] = total_max / budget;
}
BENCHMARK(BM_LocateToCommit)->Arg(0)->ArgName("table_scene")->Unit(benchmark::kMillisecond)->MinTime(2.0);
BENCHMARK(BM_LocateToCommit)->Arg(1)->ArgName("table_scene")->Unit(benchmark::kMillisecond)->MinTime(2.0);

}  // namespace

BENCHMARK_MAIN();
