// SPDX-License-Identifier: BSD-3-Clause
// The simulated board (`sqposed-sim`, the end-to-end tests, the latency benchmark): the
// daemon on the mock HAL, on simulated time (namespace sqpose::app::sim: it drives the app).
//
//  - SimDepthSource: a DepthSource that delivers a rendered Kinect-like scene (tools/synth)
//    as raw 11-bit disparity frames every 33.3 ms of the ManualClock, through the HAL's
//    frame ring; faults can be injected (device error, stall, and transport packet loss:
//    each frame is cut into the Kinect's iso packets, a random share of them is dropped and
//    the rest goes through the real Kinect reassembler, hal/depth/kinect).
//  - the camera: the HAL's ImageSequenceCamera mock, paced at 30 Hz (one image in four is
//    lost, a sequence gap), unplug/replug injectable.
//  - SimArm: the arm controller on the other end of the in-memory CAN bus, written with
//    the same codec as an arm would be: AC_Alive every 100 ms, requests with fresh request
//    ids, every PM frame through the receiver checks, results only through commits.
//  - SimBoard: all of them, the daemon, MockGpio with the reference board's e-stop line, a
//    model file, and run_for(): 1 ms ticks of simulated time (the arm, then the daemon,
//    then the clock moves on). Nothing sleeps. An analysis takes no simulated time unless
//    SimOptions::stage_cost_ms says how long each stage takes: then the clock moves (and
//    the arm goes on talking) inside the analysis, between its stages.
#pragma once

#include <array>
#include <cstdint>
#include <memory>
#include <string>
#include <vector>

#include "sqpose/app/daemon.hpp"
#include "sqpose/board/mock_gpio.hpp"
#include <random>

#include "sqpose/hal/depth_frame_ring.hpp"
#include "sqpose/hal/image_sequence_camera.hpp"
#include "sqpose/hal/kinect_reassembler.hpp"
#include "sqpose/hal/mock_can_bus.hpp"
#include "sqpose/synth/kinect.hpp"

namespace sqpose::app::sim {

class SimDepthSource final : public hal::DepthSource {
 public:
  /// Renders `scene` once (with `seed`'s noise) and encodes it as raw disparity with the
  /// Kinect fallback table; intrinsics are the renderer camera's.
  /// `edit`, when given, changes the rendered depth (metres) before the encoding: a frame
  /// no scene of solids renders (a test's).
  SimDepthSource(const synth::Scene& scene, const synth::KinectModel& camera, std::uint64_t seed,
                 const hal::Clock& clock, void (*edit)(synth::DepthFrame&, const synth::KinectModel&) = nullptr);

  Status start() override;
  void stop() noexcept override;
  Result<hal::DepthFrame> next_frame(int timeout_ms) override;
  void release(const hal::DepthFrame& frame) noexcept override { ring_.release(frame.slot); }
  const hal::DepthCalibration& calibration() const noexcept override { return calibration_; }
  hal::DepthStats stats() const noexcept override { return stats_; }
  hal::SourceState state() const noexcept override { return state_; }

  /// From now on next_frame() fails with `e` (Errc::no_device: unplugged) until heal().
  void fail(Errc e) noexcept { fail_ = e; }
  /// No frames arrive (a wedged sensor that reports nothing) until heal().
  void stall() noexcept { stalled_ = true; }
  void heal() noexcept { fail_ = Errc::ok; stalled_ = false; }
  /// From now on each transport packet is lost with probability `p` (0: off; frames then
  /// skip the packet path). Whole frames the reassembler abandons never arrive.
  void set_packet_loss(double p) noexcept { packet_loss_ = p; }
  hal::MonoNs next_capture_ns() const noexcept { return next_ns_; }
  static constexpr hal::MonoNs kPeriodNs = 33'366'700;  ///< 29.97 Hz, as a Kinect v1

 private:
  const hal::Clock& clock_;
  hal::DepthCalibration calibration_;
  std::vector<std::uint16_t> raw_;
  hal::DepthFrameRing ring_;
  hal::DepthStats stats_{};
  hal::SourceState state_ = hal::SourceState::stopped;
  hal::MonoNs next_ns_ = 0;
  std::uint64_t sequence_ = 0;
  Errc fail_ = Errc::ok;
  bool stalled_ = false;
  // the packet path
  struct Sink final : hal::kinect::FrameSink {
    SimDepthSource* self = nullptr;
    void on_frame(const hal::kinect::AssembledFrame& f) noexcept override;
  };
  Result<hal::DepthFrame> next_frame_packets(std::uint32_t dropped);
  double packet_loss_ = 0;
  std::mt19937_64 loss_rng_{12345};
  std::vector<std::uint8_t> packed_;   ///< raw_ as 11-bit packed, once
  std::vector<std::uint8_t> packet_;   ///< one iso packet
  Sink sink_;
  std::unique_ptr<hal::kinect::DepthReassembler> reassembler_;
  std::uint8_t packet_seq_ = 0;
  std::array<hal::MonoNs, 8> capture_ns_{};  ///< by frame number % 8 (the packets' timestamp)
  std::uint32_t emitted_ = 0;               ///< frames the reassembler completed this call
};

/// A status frame as the arm received it.
struct StatusRecord {
  hal::MonoNs at_ns = 0;
  protocol::StatusMsg status{};
};

class SimArm {
 public:
  SimArm(hal::CanLink& link, const hal::Clock& clock, protocol::MessageIds ids);

  /// Sends AC_Alive when due (unless silenced) and takes every frame from the PM.
  void step();
  /// Sends a request with a fresh request id. \return the id.
  std::uint8_t request(protocol::Command c, protocol::FrameSel frame = protocol::FrameSel::camera,
                       std::uint8_t target_class = 0, protocol::SelectMode select = protocol::SelectMode::nearest,
                       std::uint16_t timeout_ms = 0);
  /// Sends the last request again (same id, next counter), as an arm does without an echo.
  void resend();
  /// request(c, ...) in the first step() at or after `at_ns` (one at a time). \return the
  /// id it will have.
  std::uint8_t request_at(hal::MonoNs at_ns, protocol::Command c, protocol::FrameSel frame = protocol::FrameSel::camera);
  bool request_pending() const noexcept { return pending_; }
  void set_alive(bool on) noexcept { alive_ = on; }
  void set_arm_state(protocol::ArmState s) noexcept { arm_state_ = s; }
  /// Sends a raw frame (for corruption tests).
  void send_raw(const CanFrame& f);
  protocol::TxCounters& counters() noexcept { return tx_; }

  // What arrived.
  const std::vector<StatusRecord>& statuses() const noexcept { return statuses_; }
  const std::vector<protocol::CommittedResult>& results() const noexcept { return results_; }
  /// The first status echoing `request_id` received at or after `since_ns`, or nullptr.
  const StatusRecord* first_echo(std::uint8_t request_id, hal::MonoNs since_ns) const noexcept;
  const protocol::ReceiverStats& rx_stats() const noexcept { return rx_.stats(); }
  const protocol::ResultAssembler& assembler() const noexcept { return assembler_; }
  std::uint64_t data_frames() const noexcept { return data_frames_; }
  /// When the last PM data frame arrived (it was sent in the PM's step 1 ms before).
  hal::MonoNs last_data_ns() const noexcept { return last_data_ns_; }
  hal::MonoNs last_request_ns() const noexcept { return last_request_ns_; }
  std::uint8_t last_request_id() const noexcept { return last_request_.request_id; }
  /// Forget what arrived (keeps the reserved capacity: no allocation).
  void clear() noexcept;

 private:
  hal::CanLink& link_;
  const hal::Clock& clock_;
  protocol::MessageIds ids_;
  protocol::TxCounters tx_;
  protocol::Receiver rx_;
  protocol::ResultAssembler assembler_;
  bool alive_ = true;
  protocol::ArmState arm_state_ = protocol::ArmState::idle;
  hal::MonoNs next_alive_ns_ = 0;
  std::uint8_t next_id_ = 1;
  protocol::PoseRequest last_request_{};
  hal::MonoNs last_request_ns_ = 0;
  std::vector<StatusRecord> statuses_;
  std::vector<protocol::CommittedResult> results_;
  std::uint64_t data_frames_ = 0;
  hal::MonoNs last_data_ns_ = 0;
  bool pending_ = false;
  hal::MonoNs pending_at_ = 0;
  protocol::Command pending_command_ = protocol::Command::none;
  protocol::FrameSel pending_frame_ = protocol::FrameSel::camera;
};

/// Simulated time each analysis stage takes (ms; 0 = none, the default).
struct StageCosts {
  int convert = 0, plane = 0, segment = 0, fit_object = 0, select = 0;
};

struct SimOptions {
  std::uint64_t seed = 7;         ///< render noise
  bool table_scene = false;       ///< false: the demo scene; true: synth::make_table_scene(seed)
  std::string models_path;        ///< empty: a file in a fresh directory under /tmp
  bool quiet = true;              ///< the daemon's logs not on stderr
  bool keep_logs = false;         ///< quiet: keep the lines (log_lines(); allocates per line)
  bool camera = true;             ///< the mock colour camera (30 Hz, one image in four lost)
  StageCosts stage_cost_ms{};     ///< simulated analysis time, stage by stage
  /// Changes the rendered depth (metres) before it is encoded (SimDepthSource); nullptr:
  /// the scene as rendered.
  void (*edit_depth)(synth::DepthFrame&, const synth::KinectModel&) = nullptr;
  Config config{};                ///< depth/can/gpio fields are overridden for the sim
  /// The simulated mount is known: the support plane's "up" from the base (scene.up =
  /// base) within 25 degrees; false: config's up and max_tilt_deg as given.
  bool up_from_base = true;
};

/// The demo scene: a can, a box and a tall box on a table seen from 45 degrees, 0.9-1.2 m
/// away, apart from each other.
synth::Scene demo_scene();
/// The camera of the simulated board (the renderer's Kinect-like model; its disparity
/// quantisation is off because the raw 11-bit encoding quantises).
synth::KinectModel sim_camera();
/// base_T_camera of the simulated board: the camera 0.4 m above and 0.1 m behind the arm
/// base, looking down 45 degrees.
void sim_extrinsics(Config& c);

class SimBoard {
 public:
  explicit SimBoard(const SimOptions& options = {});
  ~SimBoard();

  hal::ManualClock& clock() noexcept { return clock_; }
  hal::MockCanBus& bus() noexcept { return bus_; }
  SimDepthSource& depth() noexcept { return *depth_; }
  /// The camera (nullptr when SimOptions::camera is false).
  hal::ImageSequenceCamera* camera() noexcept { return camera_.get(); }
  board::MockGpio& gpio() noexcept { return gpio_; }
  SimArm& arm() noexcept { return *arm_; }
  Daemon& daemon() noexcept { return *daemon_; }
  ModelStore& models() noexcept { return *models_; }
  const Config& config() const noexcept { return config_; }
  const synth::Scene& scene() const noexcept { return scene_; }
  const std::vector<std::string>& log_lines() const noexcept { return log_lines_; }

  /// Starts the daemon. \return its start status.
  Status start();
  /// Runs `ms` ticks of 1 ms: arm.step(), daemon.step(), then the clock moves 1 ms. With
  /// stage costs a tick whose daemon.step() runs an analysis moves the clock by the
  /// analysis's cost as well: `ms` ticks are then more than `ms` ms of simulated time.
  void run_for(int ms);
  /// Runs until `done()` or `max_ms` passed. \return true when done() became true.
  template <typename F>
  bool run_until(F done, int max_ms) {
    for (int i = 0; i < max_ms; ++i) {
      if (done()) return true;
      tick();
    }
    return done();
  }
  void tick();
  /// Called once per simulated millisecond, before the arm's step (also inside an analysis
  /// with stage costs): a third node on the bus, a script. nullptr: none.
  void set_background(void (*fn)(void* ctx, hal::MonoNs now), void* ctx) noexcept {
    background_ = fn;
    background_ctx_ = ctx;
  }
  /// How many simulated ms the stage hook let pass (inside analyses).
  std::uint64_t stage_ms() const noexcept { return stage_ms_; }
  /// Requests the arm sent while the daemon was inside an analysis.
  std::uint64_t requests_during_analysis() const noexcept { return requests_during_analysis_; }

  /// The truth object nearest (by centre) to a camera-frame point, or -1.
  int nearest_truth(const Vec3d& camera_point) const;
  /// A result decoded by the arm, back in the camera frame (undoing the extrinsics when
  /// the request chose the robot base).
  Superquadric to_camera(const protocol::ObjectResult& r, protocol::FrameSel frame) const;

 private:
  static void on_log(void* self, Level level, const char* line);
  static void on_stage(void* self, Stage done);
  void one_ms();
  Config config_;
  synth::Scene scene_;
  hal::ManualClock clock_{1'000'000'000};
  hal::MockCanBus bus_;
  std::unique_ptr<SimDepthSource> depth_;
  std::unique_ptr<hal::ImageSequenceCamera> camera_;
  StageCosts costs_{};
  void (*background_)(void*, hal::MonoNs) = nullptr;
  void* background_ctx_ = nullptr;
  std::uint64_t stage_ms_ = 0;
  std::uint64_t requests_during_analysis_ = 0;
  bool in_stage_ = false;
  board::MockGpio gpio_{clock_};
  NullWatchdog watchdog_;
  Log log_;
  std::unique_ptr<ModelStore> models_;
  std::unique_ptr<SimArm> arm_;
  std::unique_ptr<Daemon> daemon_;
  std::string temp_dir_;
  bool quiet_ = true;
  bool keep_logs_ = false;
  std::vector<std::string> log_lines_;
};

}  // namespace sqpose::app::sim
