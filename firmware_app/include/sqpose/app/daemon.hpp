// SPDX-License-Identifier: BSD-3-Clause
// sqposed's loop: the arm protocol (docs/can-protocol.md) over a CanLink, depth frames
// from a DepthSource through the scene pipeline, the e-stop from Gpio, timers on a Clock.
//
// One thread. step() does one iteration, in this order: e-stop edges; every received CAN
// frame (requests are acknowledged here, before any frame is analysed); timers (controller
// lost, request deadline, depth frame timeout); the camera (every ready frame dequeued,
// the latest kept, the previous one requeued; faults and retries); one depth frame
// (analysed only while a request runs and only if captured after the request was
// accepted); the cyclic status; the watchdog. The caller waits between steps until
// next_wakeup() or until a descriptor is readable (real board: poll() over the CAN socket
// and the camera in main.cpp; simulated board: the ManualClock jumps).
//
// A frame's analysis runs in stages (convert, plane, segment, one fit per object,
// select). Between two stages the loop is serviced as in step() except for depth: e-stop,
// CAN (requests acknowledged), timers, camera, cyclic status, watchdog. So a request that
// arrives during an analysis is acknowledged after at most the longest single stage, not
// the whole analysis; a CANCEL, an e-stop, a deadline or a new request seen there abandons
// the analysis (nothing of it is sent). CLEAR_FAULTS' depth restart waits for the end of
// the analysis (the frame is still held).
//
// Memory: the scene workspace (about 21.5 MB, docs/scene.md) and the float depth image
// are allocated in the constructor; step() allocates nothing
// (tests/firmware_app/daemon_alloc_test.cpp).
//
// Parts: a RequestTracker (the running request, what the status says of the requests,
// resends), a CameraSupervisor (the colour camera, its fault and retries) and a
// ResultPublisher (status and result frames with their counters and tags). The Daemon
// holds them by value (no allocation, no indirection), so their headers are public too.
// It keeps the module state (faults, e-stop, LED), the depth source and the analysis.
#pragma once

#include <array>
#include <cstdint>
#include <memory>

#include "sqpose/app/camera_supervisor.hpp"
#include "sqpose/app/config.hpp"
#include "sqpose/app/log.hpp"
#include "sqpose/app/model_store.hpp"
#include "sqpose/app/request_tracker.hpp"
#include "sqpose/app/result_publisher.hpp"
#include "sqpose/app/watchdog.hpp"
#include "sqpose/core/protocol/arm_protocol.hpp"
#include "sqpose/core/scene/scene.hpp"
#include "sqpose/hal/camera_source.hpp"
#include "sqpose/hal/can_link.hpp"
#include "sqpose/hal/clock.hpp"
#include "sqpose/hal/depth_source.hpp"
#include "sqpose/hal/gpio.hpp"

namespace sqpose::app {

/// Wall time of each stage of the last analysed frame (SteadyClock, for the benchmark and
/// the logs; never used for decisions).
struct StageTimes {
  double convert_ms = 0;  ///< raw disparity -> metres -> organised cloud
  double plane_ms = 0;    ///< support plane
  double segment_ms = 0;  ///< clusters
  double fit_ms = 0;      ///< superquadric fits of every object
  double select_ms = 0;   ///< target choice, frame transform, fit RMS
  double send_ms = 0;     ///< encode + 5 frames to the link
  double total_ms() const { return convert_ms + plane_ms + segment_ms + fit_ms + select_ms + send_ms; }
};

/// The stages of a frame's analysis, between which the loop is serviced.
enum class Stage : std::uint8_t { convert, plane, segment, fit_object, select };

/// Called after each stage of an analysis, before the loop is serviced. The simulated
/// board uses it to let simulated time pass as the stage's modelled cost (the arm keeps
/// talking meanwhile); the real board has none (time passes by itself).
struct StageHook {
  void (*fn)(void* ctx, Stage done) = nullptr;
  void* ctx = nullptr;
};

struct DaemonStats {
  std::uint64_t requests = 0;         ///< accepted requests (any command)
  std::uint64_t request_resends = 0;  ///< same RequestId again: answered, not re-run
  std::uint64_t refused = 0;          ///< BUSY, INVALID, ESTOP, SENSOR_FAULT refusals
  std::uint64_t results = 0;          ///< committed results
  std::uint64_t frames = 0;           ///< depth frames received
  std::uint64_t frames_analysed = 0;
  std::uint64_t frames_stale = 0;     ///< captured before the running request: not used
  std::uint64_t tx_errors = 0;        ///< CanLink::send failures
  std::uint64_t status_sent = 0;
  std::uint64_t controller_losses = 0;
  std::uint64_t watchdog_kicks = 0;
  std::uint64_t models_stored = 0;
  std::uint64_t models_store_failed = 0; ///< LEARN ended STORE_FAILED
  std::uint64_t results_unsent = 0;     ///< results whose frames the link refused (not committed)
  std::uint64_t frames_incomplete_skipped = 0;  ///< too many lost packets: not analysed
  std::uint64_t results_holed = 0;      ///< target next to a lost-packet band: not sent
  std::uint64_t results_too_near = 0;   ///< target reaching the sensor's near limit: not sent
  std::uint64_t frames_link_down = 0;   ///< not analysed: the link could not carry a result
  std::uint64_t analyses_abandoned = 0; ///< cancelled, e-stopped or superseded mid-analysis
  std::uint64_t camera_frames = 0;      ///< camera frames dequeued
  std::uint64_t camera_dropped = 0;     ///< camera sequence gaps (frames lost before delivery)
  std::uint64_t camera_faults = 0;      ///< entries into the camera fault
  std::uint64_t camera_start_attempts = 0;
};

class Daemon {
 public:
  struct Io {
    hal::CanLink& can;
    hal::DepthSource& depth;
    hal::Gpio* gpio;  ///< nullptr: no e-stop input, no LED
    const hal::Clock& clock;
    Watchdog& watchdog;
    const Log& log;
    ModelStore& models;
    hal::CameraSource* camera = nullptr;  ///< nullptr: no colour camera
    StageHook stage_hook{};
  };
  Daemon(const Config& config, Io io);
  Daemon(const Daemon&) = delete;
  Daemon& operator=(const Daemon&) = delete;

  /// Sets the CAN filters, looks up the GPIO lines, reads the e-stop level, starts the depth
  /// source (a failure there is a sensor fault, not an error: the daemon still answers),
  /// tells the service manager it is ready. \return Errc::not_found for a configured GPIO
  /// line the board does not have, or the CAN link's error.
  Status start();
  void step();
  /// When step() must run again at the latest (the next timer).
  hal::MonoNs next_wakeup() const noexcept;
  void stop() noexcept;

  // ---- observation (tests, logs, the simulated board) ----
  protocol::ModuleState module_state() const noexcept { return module_; }
  std::uint8_t faults() const noexcept { return faults_; }
  protocol::RequestState request_state() const noexcept { return requests_.status().state; }
  bool request_running() const noexcept { return requests_.running(); }
  const protocol::ReceiverStats& rx_stats() const noexcept { return rx_.stats(); }
  const DaemonStats& stats() const noexcept { return stats_; }
  const StageTimes& last_stage_times() const noexcept { return stages_; }
  const scene::SceneResult& last_scene() const noexcept { return *scene_result_; }
  /// True while the loop keeps its status schedule on a live link (the watchdog condition).
  bool healthy() const noexcept;
  /// The newest camera frame (its buffer is held until a newer one arrives, the camera
  /// fails or stop()), or nullptr. For tracking; the pose pipeline uses depth only.
  const hal::CameraFrame* latest_camera_frame() const noexcept { return camera_.latest(); }
  /// True while the camera is configured and delivering (no camera fault).
  bool camera_ok() const noexcept { return camera_.present() && !camera_.faulted(); }

 private:
  class StageTimer;
  /// Why a request is refused; why == nullptr: it is not.
  struct Refusal {
    protocol::RequestState state = protocol::RequestState::idle;
    const char* why = nullptr;
  };

  // ---- the loop ----
  void service(hal::MonoNs now);
  void housekeeping(hal::MonoNs now);
  void check_timers(hal::MonoNs now);
  void poll_camera(hal::MonoNs now);
  /// The camera supervisor's fault into the status's fault flags.
  void take_camera_fault() noexcept;
  void refresh_estop();
  bool estop_active() const noexcept { return estop_gpio_ || estop_arm_; }
  bool link_can_send() const noexcept;
  void update_module(hal::MonoNs now);

  // ---- received frames and requests ----
  void on_frame(const CanFrame& f, hal::MonoNs now);
  void on_alive(const protocol::Alive& a, hal::MonoNs now);
  void on_request(const protocol::PoseRequest& r, hal::MonoNs now);
  Refusal refusal(const protocol::PoseRequest& r) const;
  void refuse(const protocol::PoseRequest& r, Refusal no, hal::MonoNs now);
  void cancel(const protocol::PoseRequest& r, hal::MonoNs now);
  void clear_faults(const protocol::PoseRequest& r, hal::MonoNs now);
  void begin_request(const protocol::PoseRequest& r, hal::MonoNs now);
  void end_request(protocol::RequestState s, hal::MonoNs now);
  /// PM_Status saying `shown` with the module state and faults. \return true when sent.
  bool send_status(RequestStatus shown, hal::MonoNs now, ResultSummary result = {}, std::uint8_t tag = 0,
                   std::uint8_t age = 0);

  // ---- depth frames and their analysis ----
  void restart_depth(hal::MonoNs now);
  void poll_depth(hal::MonoNs now);
  void analyse(const hal::DepthFrame& frame);
  bool run_pipeline(const hal::DepthFrame& frame, StageTimer& timer);
  bool end_stage(Stage done, double StageTimes::*field, StageTimer& timer);
  bool between_stages(Stage done, std::uint32_t generation);
  /// The index of the object the request asks for (its class and select mode), or -1.
  /// Fills rms_ for the fitted objects.
  int pick_target();
  double fit_rms(const scene::SceneObject& o) const;
  bool is_sendable(const hal::DepthFrame& frame, const scene::SceneObject& o);
  bool touches_transport_hole(const hal::DepthFrame& frame, const scene::SceneObject& o) const noexcept;
  protocol::ObjectResult to_object_result(const scene::SceneObject& o, double rms) const;
  bool store_learned_model(const Superquadric& sq);
  void publish_result(const hal::DepthFrame& frame, const protocol::ObjectResult& r, std::uint8_t object_class,
                      StageTimer& timer);

  Config config_;
  scene::SceneOptions scene_options_;  ///< scene_options(config_), once
  Io io_;
  protocol::Receiver rx_;
  DaemonStats stats_{};
  RequestTracker requests_;
  CameraSupervisor camera_;
  ResultPublisher publisher_;

  // scene memory (allocated once)
  std::unique_ptr<scene::SceneWorkspace> ws_;
  std::unique_ptr<scene::SceneResult> scene_result_;
  std::unique_ptr<float[]> depth_m_;
  std::size_t depth_capacity_ = 0;
  std::array<double, capacity::kMaxSceneObjects> rms_{};

  // GPIO
  int estop_line_ = -1, led_line_ = -1;
  bool estop_gpio_ = false, estop_arm_ = false;

  // module
  protocol::ModuleState module_ = protocol::ModuleState::boot;
  std::uint8_t faults_ = protocol::fault::controller_lost;
  bool have_frame_ = false;
  bool depth_failed_ = false;     ///< the source reported an error
  bool controller_seen_ = false;
  hal::MonoNs last_alive_ns_ = 0;
  hal::MonoNs last_frame_ns_ = 0;
  hal::MonoNs started_ns_ = 0;

  // analysis in progress (between_stages re-enters the loop)
  bool analysing_ = false;
  bool depth_restart_pending_ = false;  ///< CLEAR_FAULTS seen during an analysis

  // timers
  hal::MonoNs next_status_ns_ = 0;
  hal::MonoNs last_status_ok_ns_ = 0;
  hal::MonoNs last_kick_ns_ = 0;

  StageTimes stages_{};
};

}  // namespace sqpose::app
