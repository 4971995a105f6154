// SPDX-License-Identifier: BSD-3-Clause
// sqposed-sim: the daemon on the simulated board (see sim/README.md). A host and developer
// tool: the deployed sqposed links none of this.
//
//   sqposed-sim [options]           the arm sends one request; the decoded answer is
//                                   printed beside the truth; exit 0 when it is right
//   sqposed-sim --soak N [options]  answer N requests, every ack and result checked
//   sqposed-sim --version
#include <malloc.h>

#include <algorithm>
#include <cstdio>
#include <cstdlib>
#include <initializer_list>
#include <string>
#include <string_view>

#include "sqposed_sim.hpp"
#include "sqpose/app/config.hpp"
#include "sqpose/app/signals.hpp"
#include "sqpose/sim/soak.hpp"

namespace {

using namespace sqpose;
using namespace sqpose::app;
using sim::SimArgs;

constexpr const char* kUsage =
    "usage: sqposed-sim [--command locate|track|learn] [--frame base|camera]\n"
    "                   [--select nearest|largest|confident] [--seed N] [--table-scene]\n"
    "                   [--config FILE] [--verbose] [--soak N]\n"
    "       sqposed-sim --version\n";

// ---- the soak ----

struct SoakCtx {
  const Log* log;
  std::string path;
  double wall0;
  long rss0;
  std::size_t heap0;
};

double wall_s() { return static_cast<double>(hal::SteadyClock::instance().now_ns()) * 1e-9; }

void print_soak(const char* what, const sim::SoakReport& r, const SoakCtx& c) {
  const std::size_t heap = mallinfo2().uordblks;
  std::printf("soak %s: %llu requests (%llu cycles), %llu acked (max %.0f ms), %llu lost, %llu results, "
              "%llu wrong; simulated %.1f s, wall %.1f s; RSS %ld -> %ld kB, heap in use %zu -> %zu bytes\n",
              what, static_cast<unsigned long long>(r.requests), static_cast<unsigned long long>(r.cycles),
              static_cast<unsigned long long>(r.acked), static_cast<double>(r.max_ack_ns) * 1e-6,
              static_cast<unsigned long long>(r.lost), static_cast<unsigned long long>(r.results),
              static_cast<unsigned long long>(r.wrong_results), static_cast<double>(r.sim_ms) * 1e-3,
              wall_s() - c.wall0, c.rss0, r.rss_kb, c.heap0, heap);
  std::fflush(stdout);
}

/// The soak on a started board, under the daemon's signal handling (SIGHUP noted,
/// SIGTERM stops after the cycle). \return 0 when nothing was lost or wrong.
int run_soak(sim::SimBoard& b, const SimArgs& a) {
  Log log;
  install_signal_handlers();
  b.run_for(500);  // warm-up: the first analyses touch the workspace
  std::printf("soak: running %llu requests (SIGHUP is noted and reloads nothing, SIGTERM stops)\n",
              static_cast<unsigned long long>(a.soak));
  std::fflush(stdout);  // (stdout's buffer is allocated here, before the heap is measured)
  SoakCtx ctx{&log, a.config.empty() ? std::string("(none: defaults)") : a.config, wall_s(), sim::resident_kb(),
              mallinfo2().uordblks};
  sim::SoakOptions so;
  so.requests = a.soak;
  so.stop = stop_flag();
  so.report_every = std::max<std::uint64_t>(1000, a.soak / 10);
  so.ctx = &ctx;
  so.progress = [](void* p, const sim::SoakReport& r) { print_soak("progress", r, *static_cast<SoakCtx*>(p)); };
  so.each_cycle = [](void* p) {
    auto& c = *static_cast<SoakCtx*>(p);
    note_hup(*c.log, c.path);
  };
  const sim::SoakReport r = sim::run_soak(b, so);
  print_soak(stop_requested() ? "stopped" : "done", r, ctx);
  if (r.first_failure) std::printf("first failure: %s\n", r.first_failure);
  return r.lost == 0 && r.wrong_results == 0 && r.requests > 0 ? 0 : 1;
}

// ---- the simulated board ----

int run_sim(const SimArgs& a) {
  sim::SimOptions o;
  o.seed = a.seed;
  o.table_scene = a.table_scene;
  o.quiet = !a.verbose;
  if (!a.config.empty()) {
    auto c = load_config(a.config);
    if (!c) {
      std::fprintf(stderr, "sqposed-sim: %s\n", message(c.error()).c_str());
      return 1;
    }
    o.config = *c;
  }
  sim::SimBoard b(o);
  if (const Status s = b.start(); !s.ok()) {
    std::fprintf(stderr, "sqposed-sim: the daemon did not start: %s\n", s.detail());
    return 1;
  }
  // Let the arm's alive frames and the first depth frames arrive (BOOT -> READY).
  b.run_for(250);
  if (a.soak > 0) return run_soak(b, a);
  return sim::run_one_request(b, a);
}

// ---- the arguments ----

/// A choice option's value: its index in `names`, or -1 (after the message `what`).
int choice(std::string_view v, std::initializer_list<std::string_view> names, const char* what) {
  int k = 0;
  for (const std::string_view n : names) {
    if (v == n) return k;
    ++k;
  }
  std::fprintf(stderr, "sqposed-sim: %s\n", what);
  return -1;
}

/// A whole number of at least `min`, or false (after the message `what`).
bool number(const char* v, std::uint64_t min, std::uint64_t& out, const char* what) {
  char* end = nullptr;
  out = std::strtoull(v, &end, 10);
  if (end && !*end && out >= min) return true;
  std::fprintf(stderr, "sqposed-sim: %s\n", what);
  return false;
}

/// Reads the arguments into `a`. \return -1 to run, else the exit code (0: --version or
/// --help done, 2: a bad argument, its message printed).
int parse_args(int argc, char** argv, SimArgs& a) {
  constexpr protocol::Command kCommands[] = {protocol::Command::locate, protocol::Command::track,
                                             protocol::Command::learn};
  constexpr protocol::FrameSel kFrames[] = {protocol::FrameSel::robot_base, protocol::FrameSel::camera};
  constexpr protocol::SelectMode kSelects[] = {protocol::SelectMode::nearest, protocol::SelectMode::largest,
                                               protocol::SelectMode::most_confident};
  for (int i = 1; i < argc; ++i) {
    const std::string_view s = argv[i];
    const bool has_value = i + 1 < argc;
    int k = 0;
    if (s == "--version") {
      std::printf("sqposed-sim %s (protocol %u)\n", SQPOSE_VERSION, protocol::kProtocolVersion);
      return 0;
    }
    if (s == "--help" || s == "-h") {
      std::fputs(kUsage, stdout);
      return 0;
    }
    if (s == "--config" && has_value) {
      a.config = argv[++i];
    } else if (s == "--command" && has_value) {
      if ((k = choice(argv[++i], {"locate", "track", "learn"}, "--command locate|track|learn")) < 0) return 2;
      a.command = kCommands[k];
    } else if (s == "--frame" && has_value) {
      if ((k = choice(argv[++i], {"base", "camera"}, "--frame base|camera")) < 0) return 2;
      a.frame = kFrames[k];
    } else if (s == "--select" && has_value) {
      if ((k = choice(argv[++i], {"nearest", "largest", "confident"}, "--select nearest|largest|confident")) < 0) {
        return 2;
      }
      a.select = kSelects[k];
    } else if (s == "--seed" && has_value) {
      if (!number(argv[++i], 0, a.seed, "--seed N")) return 2;
    } else if (s == "--soak" && has_value) {
      if (!number(argv[++i], 1, a.soak, "--soak N (requests, > 0)")) return 2;
    } else if (s == "--table-scene") {
      a.table_scene = true;
    } else if (s == "--verbose") {
      a.verbose = true;
    } else {
      std::fprintf(stderr, "sqposed-sim: unknown argument '%s'\n%s", argv[i], kUsage);
      return 2;
    }
  }
  return -1;
}

}  // namespace

int main(int argc, char** argv) {
  SimArgs a;
  if (const int rc = parse_args(argc, argv, a); rc >= 0) return rc;
  return run_sim(a);
}
