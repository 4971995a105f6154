// SPDX-License-Identifier: BSD-3-Clause
// The simulated board: see sim_board.hpp.
#include "sqpose/sim/sim_board.hpp"

#include <unistd.h>

#include <algorithm>
#include <cmath>
#include <cstdio>
#include <cstdlib>
#include <numbers>

#include <Eigen/Geometry>  // cross(): declared by Eigen/Core, defined here (Release links failed without it)

#include "sqpose/hal/depth_convert.hpp"
#include "sqpose/hal/kinect_protocol.hpp"
#include "sqpose/synth/table_scene.hpp"

namespace sqpose::app::sim {
namespace {

constexpr hal::MonoNs kMs = hal::kNsPerMs;
constexpr hal::MonoNs kCameraPeriodNs = 33'333'333;  // 30 Hz

/// A superquadric standing on `table` with its foot at `foot`.
Superquadric standing(const synth::Plane& table, const Vec3d& foot, const Vec3d& a, double e1, double e2,
                      double yaw) {
  Superquadric s;
  s.a = a;
  s.e1 = e1;
  s.e2 = e2;
  const Vec3d z = table.n;
  const Vec3d x0 = (Vec3d::UnitX() - z.x() * z).normalized();
  const Vec3d y0 = z.cross(x0);
  const Vec3d x = std::cos(yaw) * x0 + std::sin(yaw) * y0;
  s.R.col(0) = x;
  s.R.col(1) = z.cross(x);
  s.R.col(2) = z;
  s.t = foot + a.z() * z;
  return s;
}

}  // namespace

synth::Scene demo_scene() {
  synth::Scene sc;
  const double el = 45.0 * std::numbers::pi / 180.0;
  const Vec3d n(0.0, -std::cos(el), -std::sin(el));
  sc.table = {n, -n.dot(Vec3d(0, 0, 1.0))};
  const Vec3d c(0, 0, 1.0);
  const Vec3d h = Vec3d::UnitX();
  const Vec3d away = n.cross(h);  // along the table, away from the camera
  // A can (nearest), a box, and a tall box behind them.
  sc.objects.push_back(standing(sc.table, c - 0.13 * h - 0.06 * away, Vec3d(0.034, 0.034, 0.060), 0.1, 1.0, 0.0));
  sc.objects.push_back(standing(sc.table, c + 0.12 * h, Vec3d(0.045, 0.060, 0.050), 0.2, 0.2, 0.4));
  sc.objects.push_back(standing(sc.table, c + 0.02 * h + 0.16 * away, Vec3d(0.030, 0.035, 0.095), 0.3, 0.5, -0.3));
  return sc;
}

synth::KinectModel sim_camera() {
  synth::KinectModel m;
  m.disparity_step = 0;  // the raw 11-bit encoding quantises instead
  return m;
}

void sim_extrinsics(Config& c) {
  const double s = std::sin(std::numbers::pi / 4), co = std::cos(std::numbers::pi / 4);
  // Columns: the camera's x (right), y (down), z (optical axis) in the base frame
  // (x forward, y left, z up).
  c.base_R_camera.col(0) = Vec3d(0, -1, 0);
  c.base_R_camera.col(1) = Vec3d(-s, 0, -co);
  c.base_R_camera.col(2) = Vec3d(co, 0, -s);
  c.base_t_camera = Vec3d(-0.1, 0.0, 0.4);
}

// ---- SimDepthSource ----

SimDepthSource::SimDepthSource(const synth::Scene& scene, const synth::KinectModel& camera, std::uint64_t seed,
                               const hal::Clock& clock, void (*edit)(synth::DepthFrame&, const synth::KinectModel&))
    : clock_(clock),
      calibration_(hal::kinect::fallback_calibration()),
      raw_(static_cast<std::size_t>(camera.width) * static_cast<std::size_t>(camera.height), hal::kRawDepthInvalid),
      ring_(static_cast<std::uint32_t>(camera.width), static_cast<std::uint32_t>(camera.height)) {
  calibration_.intrinsics = {static_cast<float>(camera.fx), static_cast<float>(camera.fy),
                             static_cast<float>(camera.cx), static_cast<float>(camera.cy)};
  calibration_.description = "simulated board: Kinect fallback depth table, the renderer's intrinsics";
  // The monotone part of the table, for a nearest-value inverse.
  std::vector<std::pair<float, std::uint16_t>> inv;
  for (std::uint16_t r = 0; r < hal::kRawDepthInvalid; ++r) {
    const float m = calibration_.metres[r];
    if (!std::isfinite(m)) continue;
    if (!inv.empty() && m <= inv.back().first) break;
    inv.emplace_back(m, r);
  }
  synth::DepthFrame f = synth::render(scene, camera, seed);
  if (edit != nullptr) edit(f, camera);
  for (std::size_t i = 0; i < raw_.size(); ++i) {
    const float z = f.depth[i];
    if (!(z > 0.0f) || inv.empty()) continue;
    auto it = std::lower_bound(inv.begin(), inv.end(), z, [](const auto& p, float v) { return p.first < v; });
    if (it == inv.end()) continue;  // beyond the table: no reading
    if (it != inv.begin() && z - (it - 1)->first < it->first - z) --it;
    raw_[i] = it->second;
  }
  // The packet path (used while set_packet_loss() > 0): the frame as the Kinect sends it.
  if (raw_.size() == hal::capacity::kDepthPixels) {
    packed_.resize(hal::kinect::kDepthPackedBytes);
    hal::kinect::pack_11bit(raw_, packed_);
    packet_.resize(hal::kinect::kPacketHeaderBytes + hal::kinect::kDepthPayloadBytes);
    sink_.self = this;
    reassembler_ = std::make_unique<hal::kinect::DepthReassembler>(sink_);
  }
}

void SimDepthSource::Sink::on_frame(const hal::kinect::AssembledFrame& f) noexcept {
  SimDepthSource& d = *self;
  const int slot = d.ring_.acquire();
  if (slot < 0) {
    ++d.stats_.frames_dropped;  // every slot held: the frame is lost
    return;
  }
  hal::kinect::unpack_11bit(f.packed, d.ring_.pixels(slot));
  hal::DepthFrame meta;
  meta.sequence = d.sequence_++;
  meta.host_ns = d.capture_ns_[f.timestamp % d.capture_ns_.size()];
  meta.device_ticks = f.timestamp;
  meta.lost_packets = f.lost_packets;
  meta.short_packets = f.short_packets;
  d.ring_.publish(slot, meta);
  ++d.stats_.frames;
  d.stats_.frames_incomplete += f.lost_packets > 0 || f.short_packets > 0;
  ++d.emitted_;
}

Result<hal::DepthFrame> SimDepthSource::next_frame_packets(std::uint32_t dropped) {
  // Frame number n's packets carry n as their timestamp; its capture time is kept by n.
  namespace k = hal::kinect;
  const std::uint32_t n = static_cast<std::uint32_t>(next_ns_ / kPeriodNs);
  capture_ns_[n % capture_ns_.size()] = next_ns_;
  stats_.frames_dropped += dropped;
  emitted_ = 0;
  for (std::uint32_t i = 0; i < k::kDepthPacketsPerFrame; ++i) {
    const std::uint8_t seq = packet_seq_++;
    const bool lost = packet_loss_ > 0 && static_cast<double>(loss_rng_() >> 11) * 0x1.0p-53 < packet_loss_;
    if (lost) {
      ++stats_.packets_lost;
      continue;
    }
    const std::uint8_t kind = i == 0 ? k::kStartOfFrame : i + 1 == k::kDepthPacketsPerFrame ? k::kEndOfFrame : k::kMiddleOfFrame;
    const std::size_t len = i + 1 == k::kDepthPacketsPerFrame ? k::kDepthLastPayloadBytes : k::kDepthPayloadBytes;
    k::write_packet_header({static_cast<std::uint8_t>(k::kStreamDepth + kind), seq, n}, packet_);
    std::copy_n(packed_.begin() + static_cast<std::ptrdiff_t>(i * k::kDepthPayloadBytes), len,
                packet_.begin() + static_cast<std::ptrdiff_t>(k::kPacketHeaderBytes));
    reassembler_->push({packet_.data(), k::kPacketHeaderBytes + len});
    ++stats_.packets;
  }
  next_ns_ += kPeriodNs;
  if (emitted_ == 0) {
    ++stats_.resyncs;  // abandoned by the reassembler (or completed with the next frame)
  }
  return ring_.try_take();
}

Status SimDepthSource::start() {
  ring_.reset();
  state_ = hal::SourceState::streaming;
  next_ns_ = clock_.now_ns() + 5 * kMs;
  return {};
}

void SimDepthSource::stop() noexcept {
  ring_.reset();
  state_ = hal::SourceState::stopped;
}

Result<hal::DepthFrame> SimDepthSource::next_frame(int /*timeout_ms*/) {
  if (state_ != hal::SourceState::streaming) return unexpected(Errc::unavailable, "not started");
  if (fail_ != Errc::ok) return unexpected(fail_, "simulated depth fault");
  const hal::MonoNs now = clock_.now_ns();
  if (stalled_) {
    next_ns_ = std::max(next_ns_, now);
    return unexpected(Errc::timeout, "simulated stall");
  }
  if (now < next_ns_) {
    // A frame the reassembler completed late (its end packet was lost) may be waiting.
    if (packet_loss_ > 0) return ring_.try_take();
    return unexpected(Errc::timeout, "no frame yet");
  }
  std::uint32_t dropped = 0;
  while (next_ns_ + kPeriodNs <= now) {  // frames nobody took in time: the newest wins
    next_ns_ += kPeriodNs;
    ++dropped;
  }
  if (packet_loss_ > 0 && reassembler_) return next_frame_packets(dropped);
  const int slot = ring_.acquire();
  if (slot < 0) return unexpected(Errc::busy, "every ring slot is held");
  std::copy(raw_.begin(), raw_.end(), ring_.pixels(slot).begin());
  hal::DepthFrame meta;
  meta.sequence = sequence_++;
  meta.host_ns = next_ns_;
  meta.dropped_before = dropped;
  ring_.publish(slot, meta);
  next_ns_ += kPeriodNs;
  ++stats_.frames;
  stats_.frames_dropped += dropped;
  return ring_.try_take();
}

// ---- SimArm ----

SimArm::SimArm(hal::CanLink& link, const hal::Clock& clock, protocol::MessageIds ids)
    : link_(link), clock_(clock), ids_(ids), rx_(ids, protocol::Receiver::Side::controller) {
  statuses_.reserve(16384);
  results_.reserve(4096);
  next_alive_ns_ = clock_.now_ns();
  const hal::CanFilter f{static_cast<std::uint16_t>(ids.base + 8), 0x7F8};
  (void)link_.set_filters({&f, 1});
}

void SimArm::clear() noexcept {
  statuses_.clear();
  results_.clear();
}

void SimArm::send_raw(const CanFrame& f) { (void)link_.send(f, 0); }

std::uint8_t SimArm::request(protocol::Command c, protocol::FrameSel frame, std::uint8_t target_class,
                             protocol::SelectMode select, std::uint16_t timeout_ms) {
  last_request_ = protocol::PoseRequest{next_id_, c, target_class, frame, select, timeout_ms};
  next_id_ = static_cast<std::uint8_t>(next_id_ == 255 ? 1 : next_id_ + 1);
  last_request_ns_ = clock_.now_ns();
  send_raw(protocol::encode(ids_, last_request_, tx_.next(protocol::Offset::request)));
  return last_request_.request_id;
}

std::uint8_t SimArm::request_at(hal::MonoNs at_ns, protocol::Command c, protocol::FrameSel frame) {
  pending_ = true;
  pending_at_ = at_ns;
  pending_command_ = c;
  pending_frame_ = frame;
  return next_id_;
}

void SimArm::resend() { send_raw(protocol::encode(ids_, last_request_, tx_.next(protocol::Offset::request))); }

void SimArm::step() {
  const hal::MonoNs now = clock_.now_ns();
  if (pending_ && now >= pending_at_) {
    pending_ = false;
    request(pending_command_, pending_frame_);
  }
  if (now >= next_alive_ns_) {
    if (alive_) {
      send_raw(protocol::encode(ids_, protocol::Alive{arm_state_, true, false}, tx_.next(protocol::Offset::alive)));
    }
    next_alive_ns_ += protocol::kAlivePeriodMs * kMs;
    if (next_alive_ns_ <= now) next_alive_ns_ = now + protocol::kAlivePeriodMs * kMs;
  }
  for (int i = 0; i < 64; ++i) {
    auto f = link_.receive(0);
    if (!f) break;
    const auto o = rx_.accept(*f);
    if (!o.ok()) continue;
    if (o.message.kind == protocol::Kind::status && statuses_.size() < statuses_.capacity()) {
      statuses_.push_back({now, o.message.status});
    }
    if (o.message.kind != protocol::Kind::status) {
      ++data_frames_;
      last_data_ns_ = now;
    }
    protocol::CommittedResult cr;
    if (assembler_.feed(o.message, now, cr) && results_.size() < results_.capacity()) results_.push_back(cr);
  }
}

const StatusRecord* SimArm::first_echo(std::uint8_t request_id, hal::MonoNs since_ns) const noexcept {
  for (const StatusRecord& s : statuses_) {
    if (s.at_ns >= since_ns && s.status.request_id == request_id) return &s;
  }
  return nullptr;
}

// ---- SimBoard ----

SimBoard::SimBoard(const SimOptions& o) : config_(o.config), quiet_(o.quiet), keep_logs_(o.keep_logs) {
  config_.depth = DepthKind::sim;
  config_.intrinsics_from_device = true;
  config_.estop_line = "SQ_ESTOP";
  config_.led_line = "SQ_STATUS_LED";
  sim_extrinsics(config_);
  // The simulated mount is known: "up" from the base, a 25 degree cone (the rendered
  // tables lie within 15 degrees of level in the base frame).
  if (o.up_from_base) {
    config_.up_from_base = true;
    config_.scene.max_tilt_deg = 25.0;
  }
  if (o.table_scene) {
    scene_ = synth::make_table_scene(o.seed).scene;
  } else {
    scene_ = demo_scene();
  }
  std::string models = o.models_path;
  if (models.empty()) {
    char dir[] = "/tmp/sqpose-sim-XXXXXX";
    if (::mkdtemp(dir)) temp_dir_ = dir;
    models = (temp_dir_.empty() ? std::string("/tmp") : temp_dir_) + "/models.txt";
  }
  config_.models_path = models;
  log_ = quiet_ ? Log(&SimBoard::on_log, this) : Log();
  log_lines_.reserve(4096);
  (void)gpio_.open(board::reference_board());
  depth_ = std::make_unique<SimDepthSource>(scene_, sim_camera(), o.seed, clock_, o.edit_depth);
  hal::CameraSource* camera = nullptr;
  if (o.camera) {
    // Four grey 640x480 images, the second lost (a sequence gap every fourth frame), looped.
    hal::ImageFormat fmt;
    fmt.pixel_format = hal::PixelFormat::grey;
    camera_ = std::make_unique<hal::ImageSequenceCamera>(fmt, clock_, kCameraPeriodNs, /*loop=*/true, /*paced=*/true);
    std::vector<std::byte> img(static_cast<std::size_t>(fmt.width) * fmt.height);
    for (int k = 0; k < 4; ++k) {
      for (std::size_t i = 0; i < img.size(); ++i) img[i] = static_cast<std::byte>((i / fmt.width + 40 * k) & 0xFF);
      (void)camera_->add_image(img, /*lost=*/k == 1);
    }
    config_.camera_device = "sim";
    camera = camera_.get();
  } else {
    config_.camera_device.clear();
  }
  costs_ = o.stage_cost_ms;
  models_ = std::make_unique<ModelStore>(models, config_.model_slots);
  if (const Status s = models_->load(); !s.ok()) log_.write(Level::error, "%s", s.message().c_str());
  arm_ = std::make_unique<SimArm>(bus_.b(), clock_, config_.ids);
  Daemon::Io io{bus_.a(), *depth_, &gpio_, clock_, watchdog_, log_, *models_};
  io.camera = camera;
  io.stage_hook = {&SimBoard::on_stage, this};
  daemon_ = std::make_unique<Daemon>(config_, io);
}

SimBoard::~SimBoard() {
  daemon_.reset();
  if (!temp_dir_.empty()) {
    ::unlink((temp_dir_ + "/models.txt").c_str());
    ::unlink((temp_dir_ + "/models.txt.tmp").c_str());
    ::rmdir(temp_dir_.c_str());
  }
}

void SimBoard::on_log(void* self, Level level, const char* line) {
  auto* b = static_cast<SimBoard*>(self);
  (void)level;
  // Kept only when asked (each line is a string: the allocation test does not ask).
  if (b->keep_logs_ && b->log_lines_.size() < b->log_lines_.capacity()) b->log_lines_.emplace_back(line);
}

Status SimBoard::start() { return daemon_->start(); }

void SimBoard::on_stage(void* self, Stage done) {
  auto* b = static_cast<SimBoard*>(self);
  const StageCosts& c = b->costs_;
  int cost = 0;
  switch (done) {
    case Stage::convert: cost = c.convert; break;
    case Stage::plane: cost = c.plane; break;
    case Stage::segment: cost = c.segment; break;
    case Stage::fit_object: cost = c.fit_object; break;
    case Stage::select: cost = c.select; break;
  }
  // The stage took `cost` ms: the world goes on meanwhile (the daemon is busy).
  b->in_stage_ = true;
  for (int i = 0; i < cost; ++i) {
    b->clock_.advance_ms(1);
    ++b->stage_ms_;
    b->one_ms();
  }
  b->in_stage_ = false;
}

void SimBoard::one_ms() {
  if (background_) background_(background_ctx_, clock_.now_ns());
  arm_->step();
  if (in_stage_ && arm_->last_request_ns() == clock_.now_ns()) ++requests_during_analysis_;
}

void SimBoard::tick() {
  one_ms();
  daemon_->step();
  clock_.advance_ms(1);
}

void SimBoard::run_for(int ms) {
  for (int i = 0; i < ms; ++i) tick();
}

int SimBoard::nearest_truth(const Vec3d& p) const {
  int best = -1;
  double d = 0;
  for (std::size_t i = 0; i < scene_.objects.size(); ++i) {
    const double e = (scene_.objects[i].t - p).norm();
    if (best < 0 || e < d) {
      best = static_cast<int>(i);
      d = e;
    }
  }
  return best;
}

Superquadric SimBoard::to_camera(const protocol::ObjectResult& r, protocol::FrameSel frame) const {
  Superquadric s;
  s.a = r.semi_axes;
  s.e1 = r.e1;
  s.e2 = r.e2;
  s.R = protocol::matrix_from_rpy(r.rpy);
  s.t = r.position;
  if (frame == protocol::FrameSel::robot_base) {
    const Mat3d Rt = config_.base_R_camera.transpose();
    s.R = Rt * s.R;
    s.t = Rt * (r.position - config_.base_t_camera);
  }
  return s;
}

}  // namespace sqpose::app::sim
