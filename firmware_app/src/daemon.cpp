// SPDX-License-Identifier: BSD-3-Clause
// sqposed's loop: see daemon.hpp and docs/can-protocol.md ("Behaviour").
#include "sqpose/app/daemon.hpp"

#include "sqpose/hal/capacity.hpp"

#include <algorithm>
#include <cmath>

namespace sqpose::app {
namespace {

using protocol::Command;
using protocol::ModuleState;
using protocol::RequestState;

constexpr hal::MonoNs ms(std::int64_t v) { return v * hal::kNsPerMs; }

double steady_ms() { return static_cast<double>(hal::SteadyClock::instance().now_ns()) * 1e-6; }

bool finds(Command c) { return c == Command::locate || c == Command::track || c == Command::learn; }

constexpr hal::MonoNs kCameraRetryMinNs = 100 * hal::kNsPerMs;
// What one step takes at most: e-stop edges (the level is read after them) and CAN frames
// (the rest waits for the next step, so a flooding bus cannot hold the loop).
constexpr int kMaxEstopEdgesPerStep = 16;
constexpr int kMaxCanFramesPerStep = 64;
// Points of an object its fit RMS samples, evenly spaced (all of a smaller object).
constexpr std::size_t kFitRmsSamples = 256;

}  // namespace

Daemon::Daemon(const Config& config, Io io)
    : config_(config),
      scene_options_(scene_options(config)),
      io_(io),
      rx_(config.ids, protocol::Receiver::Side::module),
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
  if (io_.camera) start_camera(now);
  update_module(now);
  io_.log.write(Level::notice, "sqposed started: CAN base 0x%03X, module %s", config_.ids.base,
                protocol::to_string(module_));
  io_.watchdog.ready();
  return {};
}

void Daemon::stop() noexcept {
  io_.watchdog.stopping();
  io_.depth.stop();
  release_camera_frame();
  if (io_.camera && camera_started_) io_.camera->stop();
  camera_started_ = false;
}

hal::MonoNs Daemon::next_wakeup() const noexcept {
  hal::MonoNs t = next_status_ns_;
  if (active_ && req_.command != Command::track) t = std::min(t, deadline_ns_);
  if (controller_seen_) t = std::min(t, last_alive_ns_ + ms(config_.controller_lost_ms) + 1);
  if (io_.camera && !camera_started_) t = std::min(t, camera_retry_ns_);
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
  if ((estop_gpio_ || estop_arm_) && active_) {
    io_.log.write(Level::warning, "e-stop: request %u (%s) stopped", req_.request_id, protocol::to_string(req_.command));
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
    send_status(0, now, last_confidence_, last_class_);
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
  if (estop_arm_ && active_) end_request(RequestState::estop, now);
  update_module(now);
}

void Daemon::reply(std::uint8_t request_id, RequestState s, hal::MonoNs now) {
  have_last_reply_ = true;
  last_reply_id_ = request_id;
  last_reply_state_ = s;
  state_request_id_ = request_id;
  state_ = s;
  send_status(0, now);
}

void Daemon::on_request(const protocol::PoseRequest& r, hal::MonoNs now) {
  // A resend of the running request, or of the request we answered last: answer again
  // (the current status), do not run it again. The running one is checked by its own id:
  // a refusal (BUSY) in between made another id the last answered.
  const bool resends_running = active_ && r.request_id == req_.request_id;
  if (resends_running || (have_last_reply_ && r.request_id == last_reply_id_)) {
    ++stats_.request_resends;
    send_status(0, now, last_confidence_, last_class_);
    return;
  }
  const auto refuse = [&](RequestState s, const char* why) {
    ++stats_.refused;
    io_.log.write(Level::notice, "request %u (%s) refused: %s (%s)", r.request_id, protocol::to_string(r.command),
                  protocol::to_string(s), why);
    // The status frame carries one request: a refusal while another runs echoes the
    // refused id once; the cyclic status goes back to the running request.
    have_last_reply_ = true;
    last_reply_id_ = r.request_id;
    last_reply_state_ = s;
    const std::uint8_t keep_id = state_request_id_;
    const RequestState keep = state_;
    state_request_id_ = r.request_id;
    state_ = s;
    send_status(0, now);
    if (active_) {
      state_request_id_ = keep_id;
      state_ = keep;
    }
  };
  if (const Status v = protocol::validate(r, static_cast<std::uint8_t>(config_.model_slots)); !v.ok()) {
    refuse(RequestState::invalid, v.detail());
    return;
  }
  switch (r.command) {
    case Command::cancel:
      ++stats_.requests;
      if (active_) {
        io_.log.write(Level::info, "request %u (%s) cancelled by request %u", req_.request_id,
                      protocol::to_string(req_.command), r.request_id);
        active_ = false;
      }
      reply(r.request_id, RequestState::cancelled, now);
      return;
    case Command::clear_faults:
      ++stats_.requests;
      if (depth_failed_ || (faults_ & protocol::fault::depth_sensor)) {
        if (analysing_) {
          depth_restart_pending_ = true;  // the analysed frame is still held: after it
        } else {
          restart_depth(now);
        }
      }
      if (io_.camera && (faults_ & protocol::fault::camera)) camera_retry_ns_ = now;  // retry at once
      reply(r.request_id, RequestState::accepted, now);
      if (active_) {
        // A LOCATE / TRACK / LEARN still runs (CLEAR_FAULTS does not stop it): the cyclic
        // status goes back to it, IN_PROGRESS, as its commits and its end will say.
        state_request_id_ = req_.request_id;
        state_ = RequestState::in_progress;
      } else {
        state_ = RequestState::idle;  // the cyclic status says IDLE from now on
      }
      update_module(now);
      return;
    default: break;
  }
  if (!finds(r.command)) {
    refuse(RequestState::invalid, "not a command");
    return;
  }
  if (active_) {
    refuse(RequestState::busy, "another request runs");
    return;
  }
  if (estop_gpio_ || estop_arm_) {
    refuse(RequestState::estop, "e-stop active");
    return;
  }
  if (faults_ & protocol::fault::depth_sensor) {
    refuse(RequestState::sensor_fault, "depth sensor fault");
    return;
  }
  if (r.command != Command::learn && r.target_class != 0 && !io_.models.slot(r.target_class).used) {
    refuse(RequestState::invalid, "model slot empty");
    return;
  }
  ++stats_.requests;
  active_ = true;
  ++request_gen_;
  req_ = r;
  accepted_ns_ = now;
  const int timeout = r.timeout_ms ? r.timeout_ms : config_.default_result_timeout_ms;
  deadline_ns_ = now + ms(timeout);
  analysed_any_ = false;
  logged_too_near_ = false;
  last_confidence_ = 0;
  last_class_ = 0;
  io_.log.write(Level::info, "request %u: %s class %u frame %s", r.request_id, protocol::to_string(r.command),
                r.target_class, r.frame == protocol::FrameSel::robot_base ? "ROBOT_BASE" : "CAMERA");
  reply(r.request_id, RequestState::accepted, now);
  state_ = RequestState::in_progress;
}

void Daemon::end_request(RequestState s, hal::MonoNs now) {
  if (!active_) return;
  active_ = false;
  io_.log.write(s == RequestState::result_ready ? Level::info : Level::notice, "request %u (%s) ended: %s",
                req_.request_id, protocol::to_string(req_.command), protocol::to_string(s));
  last_reply_state_ = s;
  state_request_id_ = req_.request_id;
  state_ = s;
  send_status(0, now, last_confidence_, last_class_);
}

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

void Daemon::release_camera_frame() noexcept {
  if (!have_camera_frame_) return;
  have_camera_frame_ = false;
  // After an unplug the source may no longer know the buffer: nothing to requeue then.
  (void)io_.camera->release(camera_frame_);
}

void Daemon::start_camera(hal::MonoNs now) {
  ++stats_.camera_start_attempts;
  const Status s = io_.camera->start();
  if (!s.ok()) {
    camera_failed(now, s.detail(), s.code());
    return;
  }
  camera_started_ = true;
  camera_last_ns_ = now;
  const hal::ImageFormat f = io_.camera->format();
  io_.log.write(Level::notice, "camera: streaming %ux%u %s", f.width, f.height, hal::to_string(f.pixel_format));
}

void Daemon::camera_failed(hal::MonoNs now, const char* why, Errc code) {
  release_camera_frame();
  if (camera_started_) io_.camera->stop();
  camera_started_ = false;
  const hal::MonoNs max_ns = ms(config_.camera_retry_max_ms);
  if (!(faults_ & protocol::fault::camera)) {
    ++stats_.camera_faults;
    camera_backoff_ns_ = kCameraRetryMinNs;
    faults_ |= protocol::fault::camera;
    io_.log.write(Level::warning, "camera fault: %s (%s); retrying from %lld ms, backing off to %d ms", why,
                  to_string(code), static_cast<long long>(camera_backoff_ns_ / hal::kNsPerMs),
                  config_.camera_retry_max_ms);
  } else {
    camera_backoff_ns_ = std::min(max_ns, camera_backoff_ns_ * 2);
    io_.log.write(Level::debug, "camera: retry failed: %s; next in %lld ms", why,
                  static_cast<long long>(camera_backoff_ns_ / hal::kNsPerMs));
  }
  camera_retry_ns_ = now + camera_backoff_ns_;
}

void Daemon::poll_camera(hal::MonoNs now) {
  if (!io_.camera) return;
  if (!camera_started_) {
    if (now >= camera_retry_ns_) start_camera(now);
    return;
  }
  // Every frame that is ready (bounded: the driver has at most kCameraBuffers); the
  // newest is kept, the one before goes back to the driver.
  for (std::uint32_t i = 0; i <= hal::capacity::kCameraBuffers; ++i) {
    auto f = io_.camera->next_frame(0);
    if (!f) {
      const Errc e = f.error().code;
      if (e == Errc::timeout || e == Errc::busy) break;
      camera_failed(now, f.error().detail, e);
      return;
    }
    ++stats_.camera_frames;
    stats_.camera_dropped += f->dropped_before;
    release_camera_frame();
    camera_frame_ = *f;
    have_camera_frame_ = true;
    camera_last_ns_ = now;
    if (faults_ & protocol::fault::camera) {
      faults_ &= static_cast<std::uint8_t>(~protocol::fault::camera);
      camera_backoff_ns_ = 0;
      io_.log.write(Level::notice, "camera: frames again");
    }
  }
  if (now - camera_last_ns_ > ms(config_.camera_frame_timeout_ms)) {
    camera_failed(now, "no camera frame within [camera] frame_timeout_ms", Errc::timeout);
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
    if (active_ && req_.command == Command::track) end_request(RequestState::cancelled, now);
  }
  if (active_ && req_.command != Command::track && now >= deadline_ns_) {
    end_request(analysed_any_ ? RequestState::no_target : RequestState::timeout, now);
  }
  const hal::MonoNs since = have_frame_ ? last_frame_ns_ : started_ns_;
  if (!depth_failed_ && now - since > ms(config_.frame_timeout_ms) && !(faults_ & protocol::fault::depth_sensor)) {
    io_.log.write(Level::error, "depth source: no frame for %d ms", config_.frame_timeout_ms);
    faults_ |= protocol::fault::depth_sensor;
  }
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
  if (active_ && !(estop_gpio_ || estop_arm_)) {
    if (fr->host_ns < accepted_ns_) {
      ++stats_.frames_stale;  // captured before the request: never answer with it
    } else if (!link_can_send()) {
      ++stats_.frames_link_down;  // bus-off or gone: a result could not be delivered
    } else if (fr->lost_packets > static_cast<std::uint32_t>(config_.max_lost_packets)) {
      ++stats_.frames_incomplete_skipped;  // too much of it is holes: a fit would guess
    } else {
      analyse(*fr, now);
    }
  }
  io_.depth.release(*fr);
  if (depth_restart_pending_) restart_depth(io_.clock.now_ns());
}

bool Daemon::touches_transport_hole(const hal::DepthFrame& frame, const scene::SceneObject& o) const noexcept {
  // Natural gaps (shadows, out of range) never blank a whole row of a tabletop view; a
  // lost packet (1748 bytes: about two rows) always does.
  const int h = static_cast<int>(frame.height), w = static_cast<int>(frame.width);
  for (int v = std::max(0, o.v0 - 3); v <= std::min(h - 1, o.v1 + 3); ++v) {
    const std::uint16_t* row = frame.raw.data() + static_cast<std::size_t>(v) * static_cast<std::size_t>(w);
    bool blank = true;
    for (int u = 0; u < w && blank; ++u) blank = row[u] == hal::kRawDepthInvalid;
    if (blank) return true;
  }
  return false;
}

bool Daemon::between_stages(Stage done, std::uint32_t generation) {
  if (io_.stage_hook.fn) io_.stage_hook.fn(io_.stage_hook.ctx, done);
  const hal::MonoNs now = io_.clock.now_ns();
  service(now);
  update_module(now);
  housekeeping(now);
  const bool go = active_ && request_gen_ == generation && !(estop_gpio_ || estop_arm_);
  if (!go) ++stats_.analyses_abandoned;
  return go;
}

double Daemon::fit_rms(const scene::SceneObject& o) const {
  // RMS radial distance over at most kFitRmsSamples of the object's points.
  const Superquadric& sq = o.fit.superquadric;
  const std::size_t n = o.points, stride = std::max<std::size_t>(1, n / kFitRmsSamples);
  double sum = 0;
  std::size_t used = 0;
  for (std::size_t i = 0; i < n; i += stride) {
    const Vec3f& p = ws_->cluster_points[o.first + i];
    if (!is_finite(p)) continue;
    const double d = sq.radial_distance(p.cast<double>());
    if (!std::isfinite(d)) continue;
    sum += d * d;
    ++used;
  }
  return used ? std::sqrt(sum / static_cast<double>(used)) : 1.0;
}

int Daemon::select_target(bool& any_candidate) {
  const auto& objs = scene_result_->objects;
  int best = -1;
  double best_score = 0;
  any_candidate = false;
  const Model& model = io_.models.slot(req_.command == Command::learn ? 0 : req_.target_class);
  for (std::size_t i = 0; i < objs.size(); ++i) {
    const scene::SceneObject& o = objs[i];
    if (!o.fitted || !is_finite(o.fit)) continue;
    rms_[i] = fit_rms(o);
    const Superquadric& sq = o.fit.superquadric;
    if (req_.command != Command::learn && req_.target_class != 0 && !matches(model, sq.a)) continue;
    any_candidate = true;
    double score = 0;  // larger is better
    switch (req_.select) {
      case protocol::SelectMode::nearest: score = -sq.t.norm(); break;
      case protocol::SelectMode::largest: score = sq.a.prod(); break;
      case protocol::SelectMode::most_confident: score = -rms_[i]; break;
    }
    if (best < 0 || score > best_score) {
      best = static_cast<int>(i);
      best_score = score;
    }
  }
  return best;
}

void Daemon::analyse(const hal::DepthFrame& frame, hal::MonoNs /*now*/) {
  ++stats_.frames_analysed;
  analysed_any_ = true;
  struct Analysing {  // between_stages() re-enters the loop; CLEAR_FAULTS looks at this
    bool& flag;
    explicit Analysing(bool& f) : flag(f) { flag = true; }
    ~Analysing() { flag = false; }
  } analysing(analysing_);
  const std::uint32_t gen = request_gen_;
  StageTimes st;
  double t0 = steady_ms();
  // Wall time of the stage that just ended (the loop's service between stages excluded).
  const auto lap = [&](double& field) {
    const double t = steady_ms();
    field += t - t0;
    t0 = t;
  };
  // Service the loop between stages; false: the analysis is abandoned (nothing is sent).
  const auto yield = [&](Stage done) {
    const bool go = between_stages(done, gen);
    t0 = steady_ms();
    if (!go) stages_ = st;
    return go;
  };
  const std::size_t n = static_cast<std::size_t>(frame.width) * frame.height;
  if (n > depth_capacity_ || frame.raw.size() < n) {
    io_.log.write(Level::error, "depth frame %ux%u exceeds the capacity", frame.width, frame.height);
    return;
  }
  const hal::DepthCalibration& cal = io_.depth.calibration();
  for (std::size_t i = 0; i < n; ++i) depth_m_[i] = cal.to_metres(frame.raw[i]);
  scene::Intrinsics k = config_.intrinsics;
  if (config_.intrinsics_from_device) {
    k = {cal.intrinsics.fx, cal.intrinsics.fy, cal.intrinsics.cx, cal.intrinsics.cy};
  }
  const scene::SceneOptions& opt = scene_options_;
  scene::SceneResult& out = *scene_result_;
  out.reset();
  auto cloud = scene::depth_to_points({depth_m_.get(), n}, static_cast<int>(frame.width),
                                      static_cast<int>(frame.height), k, opt, *ws_);
  if (!cloud) {
    io_.log.write(Level::error, "depth frame refused: %s", cloud.error().detail);
    return;
  }
  lap(st.convert_ms);
  if (!yield(Stage::convert)) return;
  auto plane = scene::find_support_plane(*cloud, opt, *ws_);
  for (std::size_t i = 0; i < n; ++i) out.valid_points += ws_->label[i] != scene::kLabelInvalid;
  lap(st.plane_ms);
  if (!yield(Stage::plane)) return;
  if (plane) {
    out.has_plane = true;
    out.plane = *plane;
    const bool segmented = scene::segment_objects(*cloud, *plane, opt, *ws_, out).ok();
    lap(st.segment_ms);
    if (!yield(Stage::segment)) return;
    if (segmented) {
      for (std::size_t j = 0; j < out.objects.size(); ++j) {
        scene::fit_scene_object(*cloud, *plane, opt, *ws_, out, j);
        lap(st.fit_ms);
        if (!yield(Stage::fit_object)) return;
      }
    }
  }
  scene::conclude(out);

  bool any = false;
  const int target = select_target(any);
  lap(st.select_ms);
  if (!yield(Stage::select)) return;
  if (target < 0) {
    stages_ = st;
    return;  // LOCATE/LEARN: the next frame may do; TRACK: nothing this frame
  }
  const scene::SceneObject& obj = out.objects[static_cast<std::size_t>(target)];
  if ((frame.lost_packets > 0 || frame.short_packets > 0) && touches_transport_hole(frame, obj)) {
    // A lost packet blanks whole image rows: an object next to such a band may be a
    // fragment of one (or lost its other half). Not a pose; the next frame may do.
    ++stats_.results_holed;
    stages_ = st;
    return;
  }
  if (config_.near_limit_m > 0.0) {
    // Part of it may be nearer than the sensor reads (invisible, not absent): a fragment.
    constexpr double kNearMargin = 0.01;
    const float z = obj.lo.z();  // its nearest reading, its parts' included
    if (!(z >= config_.near_limit_m + kNearMargin)) {
      ++stats_.results_too_near;
      if (!logged_too_near_) {
        io_.log.write(Level::notice, "request %u: the target reaches %.3f m, within 1 cm of the sensor's near limit (%.2f m): no pose",
                      req_.request_id, static_cast<double>(z), config_.near_limit_m);
        logged_too_near_ = true;
      }
      stages_ = st;
      return;
    }
  }
  const Superquadric& sq = obj.fit.superquadric;
  protocol::ObjectResult r;
  Mat3d R = sq.R;
  Vec3d t = sq.t;
  if (req_.frame == protocol::FrameSel::robot_base) {
    R = config_.base_R_camera * sq.R;
    t = config_.base_R_camera * sq.t + config_.base_t_camera;
  }
  r.position = t;
  r.rpy = protocol::rpy_from_matrix(R);
  r.semi_axes = sq.a;
  r.e1 = sq.e1;
  r.e2 = sq.e2;
  r.fit_rms = rms_[static_cast<std::size_t>(target)];
  r.objects_seen = static_cast<std::uint8_t>(std::min<std::size_t>(255, scene::own_objects(out)));
  // The points the fit saw (not the parts that joined the object: sqpose scene's JSON
  // counts those too).
  r.points_used = static_cast<std::uint16_t>(std::min<std::size_t>(65535, obj.points));
  const double conf = protocol::confidence_from_fit_rms(r.fit_rms);
  std::uint8_t object_class = req_.command == Command::learn ? 0 : req_.target_class;
  if (req_.command == Command::learn) {
    Model m;
    m.semi_axes = sq.a;
    m.e1 = sq.e1;
    m.e2 = sq.e2;
    const Status s = io_.models.store(req_.target_class, m);
    if (!s.ok()) {
      // Nothing changed, on disk or in memory (ModelStore::store): the LEARN failed.
      ++stats_.models_store_failed;
      io_.log.write(Level::error, "LEARN: model slot %u not stored: %s (errno %d); slot unchanged",
                    req_.target_class, s.detail(), s.error().sys_errno);
      stages_ = st;
      end_request(RequestState::store_failed, io_.clock.now_ns());
      return;
    }
    object_class = req_.target_class;
    ++stats_.models_stored;
    io_.log.write(Level::notice, "LEARN: model slot %u stored (%.1f x %.1f x %.1f mm)", req_.target_class,
                  m.semi_axes.x() * 2000, m.semi_axes.y() * 2000, m.semi_axes.z() * 2000);
  }
  const double t2 = steady_ms();
  // The e-stop may have gone active since the last look: look again, at once.
  refresh_estop();
  if (estop_gpio_ || estop_arm_) {
    stages_ = st;
    end_request(RequestState::estop, io_.clock.now_ns());
    return;
  }
  tag_ = protocol::next_result_tag(tag_);
  // An alive counter counts transmissions: a frame the link refused does not use one.
  const protocol::TxCounters before = tx_;
  constexpr protocol::Offset kParts[4] = {protocol::Offset::position, protocol::Offset::orientation,
                                          protocol::Offset::size, protocol::Offset::shape};
  const std::uint8_t c[4] = {tx_.next(kParts[0]), tx_.next(kParts[1]), tx_.next(kParts[2]), tx_.next(kParts[3])};
  bool sent = true;
  int parts_sent = 0;
  for (const CanFrame& f : protocol::encode_result(config_.ids, r, tag_, c)) {
    if (!send(f)) {
      sent = false;
      break;  // without all four parts there is no result: the rest would be noise
    }
    ++parts_sent;
  }
  if (!sent) {
    tx_ = before;
    for (int i = 0; i < parts_sent; ++i) (void)tx_.next(kParts[i]);
  }
  const hal::MonoNs tx_now = io_.clock.now_ns();
  const std::uint8_t confidence = protocol::encode_confidence(conf);
  if (sent) {
    const std::uint8_t keep_id = state_request_id_;
    const RequestState keep = state_;
    state_request_id_ = req_.request_id;
    state_ = RequestState::result_ready;
    sent = send_status(tag_, tx_now, confidence, object_class, protocol::encode_result_age(tx_now - frame.host_ns));
    if (!sent) {
      state_request_id_ = keep_id;
      state_ = keep;
    }
  }
  st.send_ms = steady_ms() - t2;
  stages_ = st;
  if (!sent) {
    // Without its commit the data frames are never a pose (docs/can-protocol.md); the
    // request goes on with the next frame (a fresh capture), until its deadline.
    ++stats_.results_unsent;
    io_.log.write(Level::warning, "request %u (%s): result not committed (CAN link refused a frame); next frame",
                  req_.request_id, protocol::to_string(req_.command));
    return;
  }
  last_confidence_ = confidence;
  last_class_ = object_class;
  ++stats_.results;
  if (req_.command == Command::track) {
    state_ = RequestState::in_progress;  // between commits
  } else {
    active_ = false;
    last_reply_state_ = RequestState::result_ready;
    io_.log.write(Level::info, "request %u (%s): result committed, tag %u, %.1f ms of analysis", req_.request_id,
                  protocol::to_string(req_.command), tag_, st.total_ms());
  }
}

bool Daemon::send(const CanFrame& f) {
  const Status s = io_.can.send(f, 0);
  if (!s.ok()) {
    if (stats_.tx_errors++ == 0 || s.code() != Errc::busy) {
      io_.log.write(Level::warning, "CAN: send 0x%03X failed: %s", f.id, s.detail());
    }
    return false;
  }
  return true;
}

bool Daemon::send_status(std::uint8_t tag, hal::MonoNs now, std::uint8_t confidence, std::uint8_t object_class,
                         std::uint8_t age) {
  protocol::StatusMsg m;
  m.result_tag = tag;
  m.request_id = state_request_id_;
  m.state = state_;
  m.module = module_;
  m.faults = faults_;
  m.confidence = confidence;
  m.object_class = object_class;
  m.age_4ms = age;
  const protocol::TxCounters before = tx_;
  const CanFrame f = protocol::encode(config_.ids, m, tx_.next(protocol::Offset::status));
  const Status s = io_.can.send(f, 0);
  if (!s.ok()) tx_ = before;  // not transmitted: the counter is not used
  if (s.ok()) {
    ++stats_.status_sent;
    last_status_ok_ns_ = now;
    return true;
  }
  if (stats_.tx_errors++ == 0 || s.code() != Errc::busy) {
    io_.log.write(Level::warning, "CAN: status send failed: %s", s.detail());
  }
  return false;
}

void Daemon::update_module(hal::MonoNs now) {
  std::uint8_t f = faults_;
  const bool lost = !controller_seen_ || now - last_alive_ns_ > ms(config_.controller_lost_ms);
  f = lost ? (f | protocol::fault::controller_lost) : (f & ~protocol::fault::controller_lost);
  f = (estop_gpio_ || estop_arm_) ? (f | protocol::fault::estop) : (f & ~protocol::fault::estop);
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
  if (active_ && (faults_ & protocol::fault::depth_sensor)) end_request(RequestState::sensor_fault, now);
  if (m != module_) {
    io_.log.write(m == ModuleState::fault ? Level::error : Level::notice, "module %s -> %s (faults 0x%X)",
                  protocol::to_string(module_), protocol::to_string(m), faults_);
    module_ = m;
    io_.watchdog.status(protocol::to_string(m));
    if (io_.gpio && led_line_ >= 0) (void)io_.gpio->set(static_cast<hal::GpioLine>(led_line_), m == ModuleState::ready);
  }
}

}  // namespace sqpose::app
