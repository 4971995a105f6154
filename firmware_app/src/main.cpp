// SPDX-License-Identifier: BSD-3-Clause
// sqposed: the perception daemon. See firmware_app/README.md.
//
//   sqposed [--config FILE]            run on the board (default /etc/sqpose/sqposed.conf)
//   sqposed --check-config FILE        parse and check a configuration, print it, exit 0/1
//   sqposed --board sim [options]      the simulated board: the arm sends one request,
//                                      the decoded answer is printed beside the truth
//   sqposed --version
#include <malloc.h>
#include <poll.h>
#include <signal.h>

#include <cmath>
#include <cstdio>
#include <cstdlib>
#include <cstring>
#include <memory>
#include <numbers>
#include <string>
#include <string_view>

#include "sqpose/app/config.hpp"
#include "sqpose/app/daemon.hpp"
#include "sqpose/app/sim_board.hpp"
#include "sqpose/app/soak.hpp"
#include "sqpose/board/board_description.hpp"
#include "sqpose/board/gpiod_gpio.hpp"
#include "sqpose/hal/fakenect_replay_source.hpp"
#include "sqpose/hal/kinect_depth_source.hpp"
#include "sqpose/hal/socketcan_link.hpp"
#include "sqpose/hal/v4l2_camera.hpp"
#include "sqpose/synth/metrics.hpp"

#ifndef SQPOSE_VERSION
#define SQPOSE_VERSION "unknown"
#endif

namespace {

using namespace sqpose;
using namespace sqpose::app;

constexpr const char* kUsage =
    "usage: sqposed [--config FILE]\n"
    "       sqposed --check-config FILE\n"
    "       sqposed --board sim [--command locate|track|learn] [--frame base|camera]\n"
    "                           [--select nearest|largest|confident] [--seed N] [--table-scene]\n"
    "                           [--config FILE] [--verbose] [--soak N]\n"
    "       sqposed --version\n";

volatile sig_atomic_t g_stop = 0;
volatile sig_atomic_t g_hup = 0;
void on_signal(int) { g_stop = 1; }
void on_hup(int) { g_hup = 1; }

/// SIGTERM/SIGINT stop the loop. SIGHUP does not terminate and reloads nothing: the
/// configuration is read once at start-up (restart to apply a changed file); it is logged.
void install_signals() {
  struct sigaction sa {};
  sa.sa_handler = on_signal;
  sigaction(SIGTERM, &sa, nullptr);
  sigaction(SIGINT, &sa, nullptr);
  struct sigaction hup {};
  hup.sa_handler = on_hup;
  sigaction(SIGHUP, &hup, nullptr);
}

void note_hup(const Log& log, const std::string& path) {
  if (!g_hup) return;
  g_hup = 0;
  log.write(Level::notice, "SIGHUP: the configuration (%s) is read only at start-up; nothing reloaded "
            "(restart sqposed to apply a change)", path.c_str());
}

int check_config(const std::string& path) {
  std::string err;
  auto c = load_config(path, err);
  if (!c) {
    std::fprintf(stderr, "sqposed: %s\n", err.c_str());
    return 1;
  }
  std::printf("%s: ok\n%s", path.c_str(), describe(*c).c_str());
  return 0;
}

// ---- the real board ----

int run_board(const std::string& path) {
  Log log;
  std::string err;
  auto cfg = load_config(path, err);
  if (!cfg) {
    log.write(Level::error, "%s", err.c_str());
    return 1;
  }
  const Config& c = *cfg;
  if (c.depth == DepthKind::sim) {
    log.write(Level::error, "%s: [depth] source = sim is only for --board sim", path.c_str());
    return 1;
  }
  hal::SocketCanLink can;
  if (const Status s = can.open(c.can_interface); !s.ok()) {
    log.write(Level::error, "CAN interface %s: %s (%s, errno %d)", c.can_interface.c_str(), s.detail(),
              to_string(s.code()), s.error().sys_errno);
    return 1;
  }
  std::unique_ptr<hal::DepthSource> depth;
  if (c.depth == DepthKind::kinect) {
    hal::KinectDepthSource::Options ko;
    ko.serial = c.kinect_serial.empty() ? nullptr : c.kinect_serial.c_str();
    depth = std::make_unique<hal::KinectDepthSource>(ko);
  } else {
    hal::FakenectReplaySource::Options ro;
    ro.directory = c.replay_dir;
    ro.pacing = hal::FakenectReplaySource::Pacing::recorded_rate;
    ro.loop = c.replay_loop;
    auto replay = std::make_unique<hal::FakenectReplaySource>(ro);
    if (const Status s = replay->open(); !s.ok()) {
      log.write(Level::error, "depth replay %s: %s", c.replay_dir.c_str(), s.detail());
      return 1;
    }
    depth = std::move(replay);
  }
  std::unique_ptr<hal::V4l2Camera> camera;
  if (!c.camera_device.empty()) {
    hal::V4l2Camera::Options co;
    co.path = c.camera_device;
    co.requested.width = static_cast<std::uint32_t>(c.camera_width);
    co.requested.height = static_cast<std::uint32_t>(c.camera_height);
    co.requested.pixel_format = c.camera_grey ? hal::PixelFormat::grey : hal::PixelFormat::yuyv;
    camera = std::make_unique<hal::V4l2Camera>(co);  // opened by Daemon::start(), retried there
  }
  std::unique_ptr<board::GpiodGpio> gpio;
  if (!c.estop_line.empty() || !c.led_line.empty()) {
    gpio = std::make_unique<board::GpiodGpio>();
    if (const Status s = gpio->open(board::reference_board()); !s.ok()) {
      log.write(Level::error, "GPIO: %s%s%s", s.detail(), gpio->missing_line() ? ": " : "",
                gpio->missing_line() ? gpio->missing_line() : "");
      return 1;
    }
  }
  ModelStore models(c.models_path, c.model_slots);
  if (!models.load(err).ok()) log.write(Level::error, "%s", err.c_str());
  SdNotify notify;
  const hal::Clock& clock = hal::SteadyClock::instance();
  Daemon::Io io{can, *depth, gpio.get(), clock, notify, log, models};
  io.camera = camera.get();
  Daemon d(c, io);
  install_signals();
  if (!d.start().ok()) return 1;
  while (!g_stop) {
    d.step();
    note_hup(log, path);
    // Wait for a CAN frame, a camera frame or the next timer; at most 2 ms, so depth frames
    // (delivered by the source's own thread, without a descriptor) are taken within 2 ms.
    const hal::MonoNs left = d.next_wakeup() - clock.now_ns();
    int timeout = static_cast<int>(std::clamp<hal::MonoNs>(left / hal::kNsPerMs, 0, 2));
    pollfd p[2] = {{can.fd(), POLLIN, 0}, {camera ? camera->fd() : -1, POLLIN, 0}};
    ::poll(p, 2, timeout);  // a negative fd is ignored by poll() (no camera, or closed)
  }
  log.write(Level::notice, "sqposed stopping");
  d.stop();
  return 0;
}

// ---- the simulated board ----

struct SimArgs {
  protocol::Command command = protocol::Command::locate;
  protocol::FrameSel frame = protocol::FrameSel::robot_base;
  protocol::SelectMode select = protocol::SelectMode::nearest;
  std::uint64_t seed = 7;
  bool table_scene = false;
  bool verbose = false;
  std::string config;
  std::uint64_t soak = 0;  ///< > 0: answer this many requests (sim::run_soak) and report
};

void print_row(const char* name, const Vec3d& got, const Vec3d& truth, double scale, const char* unit) {
  std::printf("  %-16s %9.1f %9.1f %9.1f   %9.1f %9.1f %9.1f   %s\n", name, got.x() * scale, got.y() * scale,
              got.z() * scale, truth.x() * scale, truth.y() * scale, truth.z() * scale, unit);
}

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

int run_soak(sim::SimBoard& b, const SimArgs& a) {
  Log log;
  install_signals();
  b.run_for(500);  // warm-up: the first analyses touch the workspace
  std::printf("soak: running %llu requests (SIGHUP is noted and reloads nothing, SIGTERM stops)\n",
              static_cast<unsigned long long>(a.soak));
  std::fflush(stdout);  // (stdout's buffer is allocated here, before the heap is measured)
  SoakCtx ctx{&log, a.config.empty() ? std::string("(none: defaults)") : a.config, wall_s(), sim::resident_kb(),
              mallinfo2().uordblks};
  sim::SoakOptions so;
  so.requests = a.soak;
  so.stop = &g_stop;
  so.report_every = std::max<std::uint64_t>(1000, a.soak / 10);
  so.ctx = &ctx;
  so.progress = [](void* p, const sim::SoakReport& r) { print_soak("progress", r, *static_cast<SoakCtx*>(p)); };
  so.each_cycle = [](void* p) {
    auto& c = *static_cast<SoakCtx*>(p);
    note_hup(*c.log, c.path);
  };
  const sim::SoakReport r = sim::run_soak(b, so);
  print_soak(g_stop ? "stopped" : "done", r, ctx);
  if (r.first_failure) std::printf("first failure: %s\n", r.first_failure);
  return r.lost == 0 && r.wrong_results == 0 && r.requests > 0 ? 0 : 1;
}

int run_sim(const SimArgs& a) {
  sim::SimOptions o;
  o.seed = a.seed;
  o.table_scene = a.table_scene;
  o.quiet = !a.verbose;
  if (!a.config.empty()) {
    std::string err;
    auto c = load_config(a.config, err);
    if (!c) {
      std::fprintf(stderr, "sqposed: %s\n", err.c_str());
      return 1;
    }
    o.config = *c;
  }
  sim::SimBoard b(o);
  if (const Status s = b.start(); !s.ok()) {
    std::fprintf(stderr, "sqposed --board sim: the daemon did not start: %s\n", s.detail());
    return 1;
  }
  // Let the arm's alive frames and the first depth frames arrive (BOOT -> READY).
  b.run_for(250);
  if (a.soak > 0) return run_soak(b, a);
  const protocol::ModuleState before = b.daemon().module_state();
  const std::uint8_t id = b.arm().request(a.command, a.frame, a.command == protocol::Command::learn ? 1 : 0, a.select);
  const hal::MonoNs t0 = b.clock().now_ns();
  b.run_for(2);  // the request reaches the daemon, the ack the arm
  b.run_until([&] { return !b.arm().results().empty() || !b.daemon().request_running(); }, 3000);
  b.run_for(a.command == protocol::Command::track ? 200 : 5);  // TRACK: a few more results
  const bool done = !b.arm().results().empty();
  const auto* ack = b.arm().first_echo(id, t0);
  const char* frame_name = a.frame == protocol::FrameSel::robot_base ? "ROBOT_BASE" : "CAMERA";
  std::printf("sqposed %s --board sim: a simulated Kinect v1 view of %zu objects on a table; the simulated arm\n"
              "controller on an in-memory CAN bus (base 0x%03X); simulated time.\n",
              SQPOSE_VERSION, b.scene().objects.size(), b.config().ids.base);
  std::printf("module %s; arm -> %s, request %u, frame %s, select %s\n", protocol::to_string(before),
              protocol::to_string(a.command), id, frame_name,
              a.select == protocol::SelectMode::nearest ? "nearest" : a.select == protocol::SelectMode::largest ? "largest" : "most confident");
  if (!ack) {
    std::printf("no acknowledgement received\n");
    return 1;
  }
  std::printf("PM ack: %s after %.0f ms\n", protocol::to_string(ack->status.state), (ack->at_ns - t0) * 1e-6);
  if (!done || b.arm().results().empty()) {
    std::printf("no committed result: request state %s, module %s, faults 0x%X\n",
                protocol::to_string(b.daemon().request_state()), protocol::to_string(b.daemon().module_state()),
                b.daemon().faults());
    return 1;
  }
  const protocol::CommittedResult& r = b.arm().results().front();
  std::printf("PM result: committed tag %u after %.0f ms (result age %u ms), confidence %.1f %%, %u objects seen, "
              "%u points\n",
              r.tag, (r.commit_ns - t0) * 1e-6, r.status.age_4ms * 4u, r.status.confidence * 0.5,
              r.result.objects_seen, r.result.points_used);
  // Truth: the object the daemon should have chosen.
  const Superquadric got_cam = b.to_camera(r.result, a.frame);
  const int k = b.nearest_truth(got_cam.t);
  const Superquadric& truth_cam = b.scene().objects[static_cast<std::size_t>(k)];
  Superquadric truth = truth_cam;
  if (a.frame == protocol::FrameSel::robot_base) {
    truth.R = b.config().base_R_camera * truth_cam.R;
    truth.t = b.config().base_R_camera * truth_cam.t + b.config().base_t_camera;
  }
  int expected = -1;  // the truth object the select mode designates
  double best = 0;
  for (std::size_t i = 0; i < b.scene().objects.size(); ++i) {
    const Superquadric& s = b.scene().objects[i];
    const double score = a.select == protocol::SelectMode::largest ? s.a.prod() : -s.t.norm();
    if (expected < 0 || score > best) {
      expected = static_cast<int>(i);
      best = score;
    }
  }
  const double deg = 180.0 / std::numbers::pi;
  std::printf("\n  %-16s %29s   %29s\n", frame_name, "decoded from CAN", "truth (scene object)");
  print_row("position", r.result.position, truth.t, 1000.0, "mm");
  print_row("roll pitch yaw", r.result.rpy, protocol::rpy_from_matrix(truth.R), deg, "deg");
  print_row("semi-axes", r.result.semi_axes, truth.a, 1000.0, "mm");
  std::printf("  %-16s %9.2f %9.2f %9s   %9.2f %9.2f\n", "e1 e2", r.result.e1, r.result.e2, "", truth.e1, truth.e2);
  const eval::ObjectError e = eval::evaluate(got_cam, truth_cam);
  std::printf("\n  object %d of %zu (%s: object %d); centre error %.1f mm, principal axis %.1f deg, "
              "volume IoU %.2f, fit RMS %.1f mm\n",
              k, b.scene().objects.size(), a.select == protocol::SelectMode::largest ? "largest" : "nearest", expected,
              e.centroid_m * 1000.0, e.axis_deg, e.iou, r.result.fit_rms * 1000.0);
  std::printf("  (the semi-axes and angles of a superquadric are defined up to its symmetries: compare\n"
              "   the centre, the principal axis and the IoU)\n");
  const StageTimes& st = b.daemon().last_stage_times();
  std::printf("  analysis of the frame (host wall time): convert %.1f, plane %.1f, segment %.1f, fit %.1f, "
              "select %.1f, send %.2f ms: %.1f ms\n",
              st.convert_ms, st.plane_ms, st.segment_ms, st.fit_ms, st.select_ms, st.send_ms, st.total_ms());
  const auto& pm = b.daemon().rx_stats();
  const auto& ac = b.arm().rx_stats();
  std::printf("  bus: PM accepted %llu, rejected %llu; arm accepted %llu, rejected %llu; %zu results committed\n",
              static_cast<unsigned long long>(pm.accepted), static_cast<unsigned long long>(pm.rejected()),
              static_cast<unsigned long long>(ac.accepted), static_cast<unsigned long long>(ac.rejected()),
              b.arm().results().size());
  if (k != expected && a.select != protocol::SelectMode::most_confident) {
    std::printf("the committed object is not the one the select mode designates\n");
    return 1;
  }
  if (e.centroid_m > 0.02) {
    std::printf("the centre is off by more than 20 mm\n");
    return 1;
  }
  return 0;
}

}  // namespace

int main(int argc, char** argv) {
  std::string config = "/etc/sqpose/sqposed.conf";
  bool sim = false;
  SimArgs sa;
  for (int i = 1; i < argc; ++i) {
    const std::string_view s = argv[i];
    const bool has_value = i + 1 < argc;
    if (s == "--version") {
      std::printf("sqposed %s (protocol %u)\n", SQPOSE_VERSION, protocol::kProtocolVersion);
      return 0;
    }
    if (s == "--help" || s == "-h") {
      std::fputs(kUsage, stdout);
      return 0;
    }
    if (s == "--check-config" && has_value) return check_config(argv[i + 1]);
    if (s == "--config" && has_value) {
      config = argv[++i];
      sa.config = config;
      continue;
    }
    if (s == "--board" && has_value) {
      const std::string_view v = argv[++i];
      if (v == "sim") {
        sim = true;
        continue;
      }
      if (v == "real") continue;
      std::fprintf(stderr, "sqposed: unknown board '%s' (sim or real)\n%s", argv[i], kUsage);
      return 2;
    }
    if (s == "--command" && has_value) {
      const std::string_view v = argv[++i];
      if (v == "locate") sa.command = protocol::Command::locate;
      else if (v == "track") sa.command = protocol::Command::track;
      else if (v == "learn") sa.command = protocol::Command::learn;
      else { std::fprintf(stderr, "sqposed: --command locate|track|learn\n"); return 2; }
      continue;
    }
    if (s == "--frame" && has_value) {
      const std::string_view v = argv[++i];
      if (v == "base") sa.frame = protocol::FrameSel::robot_base;
      else if (v == "camera") sa.frame = protocol::FrameSel::camera;
      else { std::fprintf(stderr, "sqposed: --frame base|camera\n"); return 2; }
      continue;
    }
    if (s == "--select" && has_value) {
      const std::string_view v = argv[++i];
      if (v == "nearest") sa.select = protocol::SelectMode::nearest;
      else if (v == "largest") sa.select = protocol::SelectMode::largest;
      else if (v == "confident") sa.select = protocol::SelectMode::most_confident;
      else { std::fprintf(stderr, "sqposed: --select nearest|largest|confident\n"); return 2; }
      continue;
    }
    if (s == "--seed" && has_value) {
      char* end = nullptr;
      sa.seed = std::strtoull(argv[++i], &end, 10);
      if (!end || *end) { std::fprintf(stderr, "sqposed: --seed N\n"); return 2; }
      continue;
    }
    if (s == "--table-scene") { sa.table_scene = true; continue; }
    if (s == "--soak" && has_value) {
      char* end = nullptr;
      sa.soak = std::strtoull(argv[++i], &end, 10);
      if (!end || *end || sa.soak == 0) { std::fprintf(stderr, "sqposed: --soak N (requests, > 0)\n"); return 2; }
      continue;
    }
    if (s == "--verbose") { sa.verbose = true; continue; }
    std::fprintf(stderr, "sqposed: unknown argument '%s'\n%s", argv[i], kUsage);
    return 2;
  }
  if (sim) return run_sim(sa);
  if (!sa.config.empty() || argc == 1) return run_board(config);
  return run_board(config);
}
