// SPDX-License-Identifier: BSD-3-Clause
// sqposed's loop: see daemon.hpp and docs/can-protocol.md ("Behaviour").
#include "sqpose/app/daemon.hpp"

#include <algorithm>

namespace sqpose::app {
namespace {

using protocol::Command;
using protocol::ModuleState;
using protocol::RequestState;

constexpr hal::MonoNs ms(std::int64_t v) { return v * hal::kNsPerMs; }

/// LOCATE, TRACK and LEARN look for objects (CANCEL and CLEAR_FAULTS do not).
bool looks_for_objects(Command c) { return c == Command::locate || c == Command::track || c == Command::learn; }

// What one step takes at most: e-stop edges (the level is read after them) and CAN frames
// (the rest waits for the next step, so a flooding bus cannot hold the loop).
constexpr int kMaxEstopEdgesPerStep = 16;
constexpr int kMaxCanFramesPerStep = 64;

}  // namespace

Daemon::Daemon(const Config& config, Io io)
    : config_(config),
      scene_options_(scene_options(config)),
      io_(io),
      rx_(config.ids, protocol::Receiver::Side::module),
      camera_(io.camera, config.camera_frame_timeout_ms, config.camera_retry_max_ms, io.log, stats_),
      publisher_(io.can, config.ids, io.log, stats_),
      ws_(std::make_unique<scene::SceneWorkspace>()),
      scene_result_(std::make_unique<scene::SceneResult>()),
      depth_m_(std::make_unique<float[]>(capacity::kMaxFramePixels)),
      depth_capacity_(capacity::kMaxFramePixels) {}

Status Daemon::start() {
  const hal::MonoNs now = io_.clock.now_ns();
  started_ns_ = now;
  last_status_ok_ns_ = now;
  next_status_ns_ = now;
  last_kick_ns_ = now;
  // The PM receives its block's lower half: base .. base + 7.
  const hal::CanFilter filter{config_.ids.base, protocol::kHalfBlockMask};
  if (const Status s = io_.can.set_filters({&filter, 1}); !s.ok()) {
    io_.log.write(Level::error, "CAN: cannot set the receive filter: %s", s.detail());
    return s;
  }
  if (io_.gpio) {
    if (!config_.estop_line.empty()) {
      auto l = io_.gpio->line(config_.estop_line);
      if (!l) {
        io_.log.write(Level::error, "GPIO: the board has no e-stop line '%s'", config_.estop_line.c_str());
        return Status(Errc::not_found, "no such e-stop line");
      }
      estop_line_ = *l;
      refresh_estop();
      if (estop_gpio_) io_.log.write(Level::warning, "e-stop active at start-up");
    }
    if (!config_.led_line.empty()) {
      auto l = io_.gpio->line(config_.led_line);
      if (!l) {
        io_.log.write(Level::error, "GPIO: the board has no LED line '%s'", config_.led_line.c_str());
        return Status(Errc::not_found, "no such LED line");
      }
      led_line_ = *l;
    }
  }
  if (const Status s = io_.depth.start(); !s.ok()) {
    depth_failed_ = true;
    io_.log.write(Level::error, "depth source: cannot start (%s: %s); reporting SENSOR_FAULT",
                  to_string(s.code()), s.detail());
  }
  if (camera_.present()) {
    camera_.start(now);
    take_camera_fault();
  }
  update_module(now);
  io_.log.write(Level::notice, "sqposed started: CAN base 0x%03X, module %s", config_.ids.base,
                protocol::to_string(module_));
  io_.watchdog.ready();
  return {};
}

void Daemon::stop() noexcept {
  io_.watchdog.stopping();
  io_.depth.stop();
  camera_.stop();
}

hal::MonoNs Daemon::next_wakeup() const noexcept {
  hal::MonoNs t = next_status_ns_;
  if (requests_.running() && requests_.request().command != Command::track) t = std::min(t, requests_.deadline_ns());
  if (controller_seen_) t = std::min(t, last_alive_ns_ + ms(config_.controller_lost_ms) + 1);
  t = std::min(t, camera_.next_retry_ns());
  return t;
}

bool Daemon::healthy() const noexcept {
  const hal::LinkState ls = io_.can.state();
  const hal::MonoNs now = io_.clock.now_ns();
  return ls != hal::LinkState::down && ls != hal::LinkState::bus_off &&
         now - last_status_ok_ns_ <= 3 * ms(config_.status_period_ms);
}

void Daemon::refresh_estop() {
  if (!io_.gpio || estop_line_ < 0) return;
  auto v = io_.gpio->get(static_cast<hal::GpioLine>(estop_line_));
  if (v) estop_gpio_ = *v;
}

void Daemon::step() {
  const hal::MonoNs now = io_.clock.now_ns();
  service(now);
  // One depth frame (analysed for a running request; between_stages() services the loop).
  poll_depth(now);
  update_module(now);
  housekeeping(now);
}

bool Daemon::link_can_send() const noexcept {
  const hal::LinkState ls = io_.can.state();
  return ls != hal::LinkState::down && ls != hal::LinkState::bus_off;
}

void Daemon::service(hal::MonoNs now) {
  // 1. E-stop: drain edges, then trust the level (edges can be debounced away).
  if (io_.gpio) {
    for (int i = 0; i < kMaxEstopEdgesPerStep; ++i) {
      if (!io_.gpio->wait_event(0)) break;
    }
    refresh_estop();
  }
  if (estop_active() && requests_.running()) {
    io_.log.write(Level::warning, "e-stop: request %u (%s) stopped", requests_.request().request_id,
                  protocol::to_string(requests_.request().command));
    end_request(RequestState::estop, now);
  }
  // 2. Every frame the link holds.
  for (int i = 0; i < kMaxCanFramesPerStep; ++i) {
    auto f = io_.can.receive(0);
    if (!f) break;
    on_frame(*f, now);
  }
  // 3. Timers.
  check_timers(now);
  // 4. The camera: every ready frame, the latest kept; faults and retries.
  poll_camera(now);
}

void Daemon::housekeeping(hal::MonoNs now) {
  // 5. Cyclic status.
  if (now >= next_status_ns_) {
    send_status(requests_.status(), now, requests_.last_result());
    next_status_ns_ += ms(config_.status_period_ms);
    if (next_status_ns_ <= now) next_status_ns_ = now + ms(config_.status_period_ms);  // we fell behind
  }
  // 6. Watchdog: only while healthy.
  const hal::MonoNs wd = io_.watchdog.interval_ns();
  if (wd > 0 && now - last_kick_ns_ >= wd / 2 && healthy()) {
    io_.watchdog.kick();
    last_kick_ns_ = now;
    ++stats_.watchdog_kicks;
  }
}

void Daemon::check_timers(hal::MonoNs now) {
  const bool lost = !controller_seen_ || now - last_alive_ns_ > ms(config_.controller_lost_ms);
  const bool was_lost = (faults_ & protocol::fault::controller_lost) != 0;
  if (lost && !was_lost) {
    ++stats_.controller_losses;
    io_.log.write(Level::warning, "arm controller lost: no AC_Alive for %d ms", config_.controller_lost_ms);
    rx_.resync();  // it may come back restarted, with new counters
    faults_ |= protocol::fault::controller_lost;
    if (requests_.running() && requests_.request().command == Command::track) end_request(RequestState::cancelled, now);
  }
  if (requests_.running() && requests_.request().command != Command::track && now >= requests_.deadline_ns()) {
    end_request(requests_.analysed_any() ? RequestState::no_target : RequestState::timeout, now);
  }
  const hal::MonoNs since = have_frame_ ? last_frame_ns_ : started_ns_;
  if (!depth_failed_ && now - since > ms(config_.frame_timeout_ms) && !(faults_ & protocol::fault::depth_sensor)) {
    io_.log.write(Level::error, "depth source: no frame for %d ms", config_.frame_timeout_ms);
    faults_ |= protocol::fault::depth_sensor;
  }
}

void Daemon::poll_camera(hal::MonoNs now) {
  camera_.poll(now);
  take_camera_fault();
}

void Daemon::take_camera_fault() noexcept {
  if (camera_.faulted()) {
    faults_ |= protocol::fault::camera;
  } else {
    faults_ &= static_cast<std::uint8_t>(~protocol::fault::camera);
  }
}

void Daemon::update_module(hal::MonoNs now) {
  std::uint8_t f = faults_;
  const bool lost = !controller_seen_ || now - last_alive_ns_ > ms(config_.controller_lost_ms);
  f = lost ? (f | protocol::fault::controller_lost) : (f & ~protocol::fault::controller_lost);
  f = estop_active() ? (f | protocol::fault::estop) : (f & ~protocol::fault::estop);
  if (depth_failed_) f |= protocol::fault::depth_sensor;
  faults_ = static_cast<std::uint8_t>(f & protocol::fault::all);
  ModuleState m = ModuleState::ready;
  if (faults_ & protocol::fault::depth_sensor) {
    m = ModuleState::fault;
  } else if (!have_frame_) {
    m = ModuleState::boot;
  } else if (faults_ & (protocol::fault::controller_lost | protocol::fault::estop | protocol::fault::camera)) {
    m = ModuleState::degraded;
  }
  if (requests_.running() && (faults_ & protocol::fault::depth_sensor)) end_request(RequestState::sensor_fault, now);
  if (m != module_) {
    io_.log.write(m == ModuleState::fault ? Level::error : Level::notice, "module %s -> %s (faults 0x%X)",
                  protocol::to_string(module_), protocol::to_string(m), faults_);
    module_ = m;
    io_.watchdog.status(protocol::to_string(m));
    if (io_.gpio && led_line_ >= 0) (void)io_.gpio->set(static_cast<hal::GpioLine>(led_line_), m == ModuleState::ready);
  }
}

// ---- received frames and requests ----

void Daemon::on_frame(const CanFrame& f, hal::MonoNs now) {
  const auto o = rx_.accept(f);
  if (!o.ok()) {
    io_.log.write(Level::debug, "CAN: frame 0x%03X dropped: %s", f.id, protocol::to_string(o.reject));
    return;
  }
  if (o.message.kind == protocol::Kind::alive) on_alive(o.message.alive, now);
  if (o.message.kind == protocol::Kind::request) on_request(o.message.request, now);
}

void Daemon::on_alive(const protocol::Alive& a, hal::MonoNs now) {
  if (!controller_seen_ || (faults_ & protocol::fault::controller_lost)) {
    io_.log.write(Level::notice, "arm controller present (arm state %s)", protocol::to_string(a.arm_state));
  }
  controller_seen_ = true;
  last_alive_ns_ = now;
  const bool estop = a.arm_state == protocol::ArmState::estop;
  if (estop != estop_arm_) io_.log.write(Level::warning, "arm controller reports %s", estop ? "ESTOP" : "e-stop released");
  estop_arm_ = estop;
  if (estop_arm_) end_request(RequestState::estop, now);
  update_module(now);
}

void Daemon::on_request(const protocol::PoseRequest& r, hal::MonoNs now) {
  if (requests_.is_resend(r)) {
    // Answered again (the current status), not run again.
    ++stats_.request_resends;
    send_status(requests_.status(), now, requests_.last_result());
    return;
  }
  if (const Status v = protocol::validate(r, static_cast<std::uint8_t>(config_.model_slots)); !v.ok()) {
    refuse(r, {RequestState::invalid, v.detail()}, now);
    return;
  }
  switch (r.command) {
    case Command::cancel: cancel(r, now); return;
    case Command::clear_faults: clear_faults(r, now); return;
    default: break;
  }
  if (const Refusal no = refusal(r); no.why) {
    refuse(r, no, now);
    return;
  }
  begin_request(r, now);
}

Daemon::Refusal Daemon::refusal(const protocol::PoseRequest& r) const {
  if (!looks_for_objects(r.command)) return {RequestState::invalid, "not a command"};
  if (requests_.running()) return {RequestState::busy, "another request runs"};
  if (estop_active()) return {RequestState::estop, "e-stop active"};
  if (faults_ & protocol::fault::depth_sensor) return {RequestState::sensor_fault, "depth sensor fault"};
  if (r.command != Command::learn && r.target_class != 0 && !io_.models.slot(r.target_class).used) {
    return {RequestState::invalid, "model slot empty"};
  }
  return {};
}

void Daemon::refuse(const protocol::PoseRequest& r, Refusal no, hal::MonoNs now) {
  ++stats_.refused;
  io_.log.write(Level::notice, "request %u (%s) refused: %s (%s)", r.request_id, protocol::to_string(r.command),
                protocol::to_string(no.state), no.why);
  send_status(requests_.refuse(r.request_id, no.state), now);
}

void Daemon::cancel(const protocol::PoseRequest& r, hal::MonoNs now) {
  ++stats_.requests;
  if (requests_.running()) {
    io_.log.write(Level::info, "request %u (%s) cancelled by request %u", requests_.request().request_id,
                  protocol::to_string(requests_.request().command), r.request_id);
    requests_.cancel_running();
  }
  send_status(requests_.answer(r.request_id, RequestState::cancelled), now);
}

void Daemon::clear_faults(const protocol::PoseRequest& r, hal::MonoNs now) {
  ++stats_.requests;
  if (depth_failed_ || (faults_ & protocol::fault::depth_sensor)) {
    if (analysing_) {
      depth_restart_pending_ = true;  // the analysed frame is still held: after it
    } else {
      restart_depth(now);
    }
  }
  camera_.retry_now(now);  // a camera in fault: at once
  send_status(requests_.answer(r.request_id, RequestState::accepted), now);
  requests_.after_clear_faults();
  update_module(now);
}

void Daemon::begin_request(const protocol::PoseRequest& r, hal::MonoNs now) {
  ++stats_.requests;
  const int timeout = r.timeout_ms ? r.timeout_ms : config_.default_result_timeout_ms;
  const RequestStatus ack = requests_.begin(r, now, now + ms(timeout));
  io_.log.write(Level::info, "request %u: %s class %u frame %s", r.request_id, protocol::to_string(r.command),
                r.target_class, r.frame == protocol::FrameSel::robot_base ? "ROBOT_BASE" : "CAMERA");
  send_status(ack, now);
}

void Daemon::end_request(RequestState s, hal::MonoNs now) {
  if (!requests_.running()) return;
  const protocol::PoseRequest& req = requests_.request();
  io_.log.write(s == RequestState::result_ready ? Level::info : Level::notice, "request %u (%s) ended: %s",
                req.request_id, protocol::to_string(req.command), protocol::to_string(s));
  send_status(requests_.end(s), now, requests_.last_result());
}

bool Daemon::send_status(RequestStatus shown, hal::MonoNs now, ResultSummary result, std::uint8_t tag,
                         std::uint8_t age) {
  protocol::StatusMsg m;
  m.result_tag = tag;
  m.request_id = shown.request_id;
  m.state = shown.state;
  m.module = module_;
  m.faults = faults_;
  m.confidence = result.confidence;
  m.object_class = result.object_class;
  m.age_4ms = age;
  if (!publisher_.send_status(m)) return false;
  last_status_ok_ns_ = now;
  return true;
}

// ---- depth frames ----

void Daemon::restart_depth(hal::MonoNs now) {
  depth_restart_pending_ = false;
  io_.depth.stop();
  const Status s = io_.depth.start();
  io_.log.write(s.ok() ? Level::notice : Level::error, "CLEAR_FAULTS: depth source restart: %s",
                s.ok() ? "ok" : s.detail());
  depth_failed_ = !s.ok();
  have_frame_ = false;
  started_ns_ = now;
}

void Daemon::poll_depth(hal::MonoNs now) {
  auto fr = io_.depth.next_frame(0);
  if (!fr) {
    const Errc e = fr.error().code;
    if (e == Errc::timeout || e == Errc::busy) return;
    if (!depth_failed_) {
      io_.log.write(Level::error, "depth source failed: %s (%s)", to_string(e), fr.error().detail);
    }
    depth_failed_ = true;
    return;
  }
  ++stats_.frames;
  if (depth_failed_ || (faults_ & protocol::fault::depth_sensor)) {
    io_.log.write(Level::notice, "depth source: frames again");
  }
  depth_failed_ = false;
  faults_ &= static_cast<std::uint8_t>(~protocol::fault::depth_sensor);
  have_frame_ = true;
  last_frame_ns_ = now;
  if (requests_.running() && !estop_active()) {
    if (fr->host_ns < requests_.accepted_ns()) {
      ++stats_.frames_stale;  // captured before the request: never answer with it
    } else if (!link_can_send()) {
      ++stats_.frames_link_down;  // bus-off or gone: a result could not be delivered
    } else if (fr->lost_packets > static_cast<std::uint32_t>(config_.max_lost_packets)) {
      ++stats_.frames_incomplete_skipped;  // too much of it is holes: a fit would guess
    } else {
      analyse(*fr);
    }
  }
  io_.depth.release(*fr);
  if (depth_restart_pending_) restart_depth(io_.clock.now_ns());
}

}  // namespace sqpose::app
