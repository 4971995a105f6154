// SPDX-License-Identifier: BSD-3-Clause
// sqposed: the perception daemon. See firmware_app/README.md.
//
//   sqposed [--config FILE]            run on the board (default /etc/sqpose/sqposed.conf)
//   sqposed --check-config FILE        parse and check a configuration, print it, exit 0/1
//   sqposed --version
// The simulated board is its own program, sqposed-sim (sim/): sqposed links no mock.
#include <poll.h>

#include <algorithm>
#include <cstdio>
#include <memory>
#include <string>
#include <string_view>

#include "sqpose/app/config.hpp"
#include "sqpose/app/daemon.hpp"
#include "sqpose/app/signals.hpp"
#include "sqpose/board/board_description.hpp"
#include "sqpose/board/gpiod_gpio.hpp"
#include "sqpose/hal/fakenect_replay_source.hpp"
#include "sqpose/hal/kinect_depth_source.hpp"
#include "sqpose/hal/socketcan_link.hpp"
#include "sqpose/hal/v4l2_camera.hpp"

#ifndef SQPOSE_VERSION
#define SQPOSE_VERSION "unknown"
#endif

namespace {

using namespace sqpose;
using namespace sqpose::app;

constexpr const char* kUsage =
    "usage: sqposed [--config FILE]\n"
    "       sqposed --check-config FILE\n"
    "       sqposed --version\n"
    "(the simulated board: sqposed-sim --help)\n";

int check_config(const std::string& path) {
  auto c = load_config(path);
  if (!c) {
    std::fprintf(stderr, "sqposed: %s\n", message(c.error()).c_str());
    return 1;
  }
  std::printf("%s: ok\n%s", path.c_str(), describe(*c).c_str());
  return 0;
}

// ---- the real board ----

int run_board(const std::string& path) {
  Log log;
  auto cfg = load_config(path);
  if (!cfg) {
    log.write(Level::error, "%s", message(cfg.error()).c_str());
    return 1;
  }
  const Config& c = *cfg;
  if (c.depth == DepthKind::sim) {
    log.write(Level::error, "%s: [depth] source = sim is only for the simulated board (sqposed-sim)", path.c_str());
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
  if (const Status s = models.load(); !s.ok()) log.write(Level::error, "%s", s.message().c_str());
  SdNotify notify;
  const hal::Clock& clock = hal::SteadyClock::instance();
  Daemon::Io io{can, *depth, gpio.get(), clock, notify, log, models};
  io.camera = camera.get();
  Daemon d(c, io);
  install_signal_handlers();
  if (!d.start().ok()) return 1;
  while (!stop_requested()) {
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

}  // namespace

int main(int argc, char** argv) {
  std::string config = "/etc/sqpose/sqposed.conf";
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
      continue;
    }
    if (s == "--board" && has_value) {
      const std::string_view v = argv[++i];
      if (v == "real") continue;
      if (v == "sim") {
        std::fprintf(stderr, "sqposed: --board sim: the simulated board is its own program: run sqposed-sim "
                     "with the same options (without --board sim)\n");
        return 2;
      }
      std::fprintf(stderr, "sqposed: unknown board '%s' (real; the simulated board is sqposed-sim)\n%s",
                   argv[i], kUsage);
      return 2;
    }
    std::fprintf(stderr, "sqposed: unknown argument '%s'\n%s", argv[i], kUsage);
    return 2;
  }
  return run_board(config);
}
