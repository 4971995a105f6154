// SPDX-License-Identifier: BSD-3-Clause
// sqposed's analysis of a depth frame for the running request, in named steps: the scene
// pipeline stage by stage (the loop serviced between stages), the target, whether it may be
// sent, its result in the request's frame, LEARN's model, and the result's publication
// (data frames, then the commit). See daemon.hpp.
#include "sqpose/app/daemon.hpp"

#include <algorithm>
#include <cmath>

namespace sqpose::app {
namespace {

using protocol::Command;
using protocol::RequestState;

double steady_ms() { return static_cast<double>(hal::SteadyClock::instance().now_ns()) * 1e-6; }

// Points of an object its fit RMS samples, evenly spaced (all of a smaller object).
constexpr std::size_t kFitRmsSamples = 256;

/// Sets a flag for its lifetime.
struct ScopedFlag {
  bool& flag;
  explicit ScopedFlag(bool& f) : flag(f) { flag = true; }
  ~ScopedFlag() { flag = false; }
  ScopedFlag(const ScopedFlag&) = delete;
  ScopedFlag& operator=(const ScopedFlag&) = delete;
};

}  // namespace

/// The wall time of an analysis's stages, the loop's service between them excluded, and
/// the generation of the request the analysis runs for.
class Daemon::StageTimer {
 public:
  explicit StageTimer(std::uint32_t request_generation) : generation(request_generation), t0_(steady_ms()) {}
  /// The stage that just ended took the time since the last lap (or restart).
  void lap(double StageTimes::*field) {
    const double t = steady_ms();
    times.*field += t - t0_;
    t0_ = t;
  }
  void restart() { t0_ = steady_ms(); }

  const std::uint32_t generation;
  StageTimes times;

 private:
  double t0_;
};

void Daemon::analyse(const hal::DepthFrame& frame) {
  ++stats_.frames_analysed;
  requests_.note_analysed();
  const ScopedFlag analysing(analysing_);  // between_stages() re-enters the loop; CLEAR_FAULTS looks at this
  StageTimer timer(requests_.generation());
  if (!run_pipeline(frame, timer)) return;
  const int target = pick_target();
  if (!end_stage(Stage::select, &StageTimes::select_ms, timer)) return;
  if (target < 0) {
    stages_ = timer.times;
    return;  // LOCATE/LEARN: the next frame may do; TRACK: nothing this frame
  }
  const scene::SceneObject& obj = scene_result_->objects[static_cast<std::size_t>(target)];
  if (!is_sendable(frame, obj)) {
    stages_ = timer.times;
    return;  // not a pose; the next frame may do
  }
  const protocol::ObjectResult r = to_object_result(obj, rms_[static_cast<std::size_t>(target)]);
  const protocol::PoseRequest& req = requests_.request();
  std::uint8_t object_class = req.command == Command::learn ? 0 : req.target_class;
  if (req.command == Command::learn) {
    if (!store_learned_model(obj.fit.superquadric)) {
      stages_ = timer.times;
      end_request(RequestState::store_failed, io_.clock.now_ns());
      return;
    }
    object_class = req.target_class;
  }
  publish_result(frame, r, object_class, timer);
}

bool Daemon::run_pipeline(const hal::DepthFrame& frame, StageTimer& timer) {
  const std::size_t n = static_cast<std::size_t>(frame.width) * frame.height;
  if (n > depth_capacity_ || frame.raw.size() < n) {
    io_.log.write(Level::error, "depth frame %ux%u exceeds the capacity", frame.width, frame.height);
    return false;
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
    return false;
  }
  if (!end_stage(Stage::convert, &StageTimes::convert_ms, timer)) return false;
  auto plane = scene::find_table_plane(*cloud, opt, *ws_);
  for (std::size_t i = 0; i < n; ++i) out.valid_points += ws_->label[i] != scene::kLabelInvalid;
  if (!end_stage(Stage::plane, &StageTimes::plane_ms, timer)) return false;
  if (plane) {
    out.has_plane = true;
    out.plane = *plane;
    const bool segmented = scene::segment_objects(*cloud, *plane, opt, *ws_, out).ok();
    if (!end_stage(Stage::segment, &StageTimes::segment_ms, timer)) return false;
    if (segmented) {
      for (std::size_t j = 0; j < out.objects.size(); ++j) {
        scene::fit_scene_object(*cloud, *plane, opt, *ws_, out, j);
        if (!end_stage(Stage::fit_object, &StageTimes::fit_ms, timer)) return false;
      }
    }
  }
  scene::conclude(out);
  return true;
}

bool Daemon::end_stage(Stage done, double StageTimes::*field, StageTimer& timer) {
  timer.lap(field);
  // Service the loop between stages; false: the analysis is abandoned (nothing is sent).
  const bool go = between_stages(done, timer.generation);
  timer.restart();
  if (!go) stages_ = timer.times;
  return go;
}

bool Daemon::between_stages(Stage done, std::uint32_t generation) {
  if (io_.stage_hook.fn) io_.stage_hook.fn(io_.stage_hook.ctx, done);
  const hal::MonoNs now = io_.clock.now_ns();
  service(now);
  update_module(now);
  housekeeping(now);
  const bool go = requests_.running() && requests_.generation() == generation && !estop_active();
  if (!go) ++stats_.analyses_abandoned;
  return go;
}

int Daemon::pick_target() {
  const auto& objs = scene_result_->objects;
  const protocol::PoseRequest& req = requests_.request();
  int best = -1;
  double best_score = 0;
  const Model& model = io_.models.slot(req.command == Command::learn ? 0 : req.target_class);
  for (std::size_t i = 0; i < objs.size(); ++i) {
    const scene::SceneObject& o = objs[i];
    if (!o.fitted || !is_finite(o.fit)) continue;
    rms_[i] = fit_rms(o);
    const Superquadric& sq = o.fit.superquadric;
    if (req.command != Command::learn && req.target_class != 0 && !matches(model, sq.a)) continue;
    double score = 0;  // larger is better
    switch (req.select) {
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

bool Daemon::is_sendable(const hal::DepthFrame& frame, const scene::SceneObject& o) {
  if ((frame.lost_packets > 0 || frame.short_packets > 0) && touches_transport_hole(frame, o)) {
    // A lost packet blanks whole image rows: an object next to such a band may be a
    // fragment of one (or lost its other half).
    ++stats_.results_holed;
    return false;
  }
  if (config_.near_limit_m > 0.0) {
    // Part of it may be nearer than the sensor reads (invisible, not absent): a fragment.
    constexpr double kNearMargin = 0.01;
    const float z = o.lo.z();  // its nearest reading, its parts' included
    if (!(z >= config_.near_limit_m + kNearMargin)) {
      ++stats_.results_too_near;
      if (requests_.first_too_near()) {
        io_.log.write(Level::notice, "request %u: the target reaches %.3f m, within 1 cm of the sensor's near limit (%.2f m): no pose",
                      requests_.request().request_id, static_cast<double>(z), config_.near_limit_m);
      }
      return false;
    }
  }
  return true;
}

bool Daemon::touches_transport_hole(const hal::DepthFrame& frame, const scene::SceneObject& o) const noexcept {
  // Natural gaps (shadows, out of range) never blank a whole row of a tabletop view; a
  // lost packet (1748 bytes: about two rows) always does. Rows this near the object count.
  constexpr int kMarginRows = 3;
  const int h = static_cast<int>(frame.height), w = static_cast<int>(frame.width);
  for (int v = std::max(0, o.v0 - kMarginRows); v <= std::min(h - 1, o.v1 + kMarginRows); ++v) {
    const std::uint16_t* row = frame.raw.data() + static_cast<std::size_t>(v) * static_cast<std::size_t>(w);
    bool blank = true;
    for (int u = 0; u < w && blank; ++u) blank = row[u] == hal::kRawDepthInvalid;
    if (blank) return true;
  }
  return false;
}

protocol::ObjectResult Daemon::to_object_result(const scene::SceneObject& o, double rms) const {
  const Superquadric& sq = o.fit.superquadric;
  protocol::ObjectResult r;
  Mat3d R = sq.R;
  Vec3d t = sq.t;
  if (requests_.request().frame == protocol::FrameSel::robot_base) {
    R = config_.base_R_camera * sq.R;
    t = config_.base_R_camera * sq.t + config_.base_t_camera;
  }
  r.position = t;
  r.rpy = protocol::rpy_from_matrix(R);
  r.semi_axes = sq.a;
  r.e1 = sq.e1;
  r.e2 = sq.e2;
  r.fit_rms = rms;
  r.objects_seen = static_cast<std::uint8_t>(std::min<std::size_t>(255, scene::own_objects(*scene_result_)));
  // The points the fit saw (not the parts that joined the object: sqpose scene's JSON
  // counts those too).
  r.points_used = static_cast<std::uint16_t>(std::min<std::size_t>(65535, o.points));
  return r;
}

bool Daemon::store_learned_model(const Superquadric& sq) {
  const std::uint8_t slot = requests_.request().target_class;
  Model m;
  m.semi_axes = sq.a;
  m.e1 = sq.e1;
  m.e2 = sq.e2;
  const Status s = io_.models.store(slot, m);
  if (!s.ok()) {
    // Nothing changed, on disk or in memory (ModelStore::store): the LEARN failed.
    ++stats_.models_store_failed;
    io_.log.write(Level::error, "LEARN: model slot %u not stored: %s (errno %d); slot unchanged", slot, s.detail(),
                  s.error().sys_errno);
    return false;
  }
  ++stats_.models_stored;
  io_.log.write(Level::notice, "LEARN: model slot %u stored (%.1f x %.1f x %.1f mm)", slot, m.semi_axes.x() * 2000,
                m.semi_axes.y() * 2000, m.semi_axes.z() * 2000);
  return true;
}

void Daemon::publish_result(const hal::DepthFrame& frame, const protocol::ObjectResult& r, std::uint8_t object_class,
                            StageTimer& timer) {
  const double t_send = steady_ms();
  // The e-stop may have gone active since the last look: look again, at once.
  refresh_estop();
  if (estop_active()) {
    stages_ = timer.times;
    end_request(RequestState::estop, io_.clock.now_ns());
    return;
  }
  bool sent = publisher_.send_result(r);
  const hal::MonoNs tx_now = io_.clock.now_ns();
  const ResultSummary result{protocol::encode_confidence(protocol::confidence_from_fit_rms(r.fit_rms)), object_class};
  if (sent) {
    sent = send_status(requests_.commit_status(), tx_now, result, publisher_.tag(),
                       protocol::encode_result_age(tx_now - frame.host_ns));
  }
  timer.times.send_ms = steady_ms() - t_send;
  stages_ = timer.times;
  const protocol::PoseRequest& req = requests_.request();
  if (!sent) {
    // Without its commit the data frames are never a pose (docs/can-protocol.md); the
    // request goes on with the next frame (a fresh capture), until its deadline.
    ++stats_.results_unsent;
    io_.log.write(Level::warning, "request %u (%s): result not committed (CAN link refused a frame); next frame",
                  req.request_id, protocol::to_string(req.command));
    return;
  }
  requests_.committed(result);
  ++stats_.results;
  if (!requests_.running()) {
    io_.log.write(Level::info, "request %u (%s): result committed, tag %u, %.1f ms of analysis", req.request_id,
                  protocol::to_string(req.command), publisher_.tag(), timer.times.total_ms());
  }
}

}  // namespace sqpose::app
