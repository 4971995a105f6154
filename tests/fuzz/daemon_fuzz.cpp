// SPDX-License-Identifier: BSD-3-Clause
// The daemon's request state machine (firmware_app/src/daemon.cpp, docs/can-protocol.md
// "Behaviour") driven by a sequence of operations read from the input: arbitrary CAN
// frames and well-formed AC_PoseRequest / AC_Alive frames (the real codec, fuzz-chosen
// fields and counters) from the controller's side, simulated time, the e-stop input, depth
// source and CAN transmit faults. Operations whose byte has bit 7 set are delivered
// inside an analysis instead, from the stage hook (a CANCEL, an e-stop, a deadline between
// two stages). Everything per input is fresh (daemon, bus, clock, GPIO, model file); only
// the depth frame (the demo scene rendered at 160x120) is made once per process.
//
// Every frame the daemon sends is checked as it leaves, with the daemon's own observable
// state at each checkpoint (every stage hook and the end of every step). A checkpoint's
// segment holds at most one controller frame, so what the daemon made of it is known
// exactly (a shadow protocol::Receiver, checked against the daemon's rx_stats()).
// Invariants:
//  - every PM frame is a PM identifier, DLC 8, decodes with the codec (CRC), and its
//    alive counter is exactly the previous one + 1 for its identifier;
//  - a commit (ResultTag != 0) is RESULT_READY, follows its four data frames (same tag)
//    at once, and is for the request the daemon accepted (its id, class), while it runs:
//    never after its CANCEL, its end (any final state), its deadline (LOCATE / LEARN), at
//    most once for LOCATE / LEARN, never from a frame captured before the request was
//    accepted, never while the e-stop (input or ArmState ESTOP) is active;
//  - data frames only inside such a commit;
//  - an ACCEPTED ack only for the new LOCATE / TRACK / LEARN / CLEAR_FAULTS of the
//    segment; IN_PROGRESS only for the running request; a final state (CANCELLED, ESTOP,
//    TIMEOUT, NO_TARGET, SENSOR_FAULT, STORE_FAILED) only for the running request or when
//    none runs;
//  - request_running() is true exactly while the accepted request has not ended on the
//    bus (up to lost transmissions), and request_state() says IN_PROGRESS exactly then;
//  - the e-stop fault flag follows the e-stop input and ArmState, FAULT follows the depth flag;
//  - bounded work per input (operations, steps and analyses are capped).
#include <unistd.h>

#include <algorithm>
#include <cmath>
#include <cstdint>
#include <cstdio>
#include <cstdlib>
#include <cstring>
#include <optional>
#include <string>
#include <vector>

#include "fuzz_check.hpp"
#include "scratch.hpp"
#include "sqpose/app/daemon.hpp"
#include "sqpose/sim/sim_board.hpp"
#include "sqpose/board/board_description.hpp"
#include "sqpose/board/mock_gpio.hpp"
#include "sqpose/hal/can_error.hpp"
#include "sqpose/hal/clock.hpp"
#include "sqpose/hal/depth_convert.hpp"
#include "sqpose/hal/mock_can_bus.hpp"
#include "sqpose/synth/kinect.hpp"

namespace {

using namespace sqpose;
using protocol::Command;
using protocol::Kind;
using protocol::RequestState;

constexpr hal::MonoNs kMs = hal::kNsPerMs;
constexpr int kMaxOps = 400;
constexpr int kMaxSteps = 1500;
constexpr std::uint64_t kMaxAnalyses = 12;
constexpr int kMaxHookOps = 4;  ///< non-returning operations one stage hook may apply

// ---- the depth frame: rendered once per process ----

struct Rendered {
  int width = 0, height = 0;
  hal::DepthCalibration calibration;
  std::vector<std::uint16_t> raw;
};

const Rendered& rendered() {
  static const Rendered r = [] {
    Rendered out;
    synth::KinectModel cam = app::sim::sim_camera();
    // A quarter of the Kinect's resolution: the same view, 16 times cheaper to analyse.
    cam.width = 160;
    cam.height = 120;
    cam.fx /= 4;
    cam.fy /= 4;
    cam.cx = (cam.cx + 0.5) / 4 - 0.5;
    cam.cy = (cam.cy + 0.5) / 4 - 0.5;
    out.width = cam.width;
    out.height = cam.height;
    out.calibration = hal::kinect::fallback_calibration();
    out.calibration.intrinsics = {static_cast<float>(cam.fx), static_cast<float>(cam.fy),
                                  static_cast<float>(cam.cx), static_cast<float>(cam.cy)};
    out.calibration.description = "fuzz: Kinect fallback table, 160x120 renderer intrinsics";
    // Metres -> raw disparity: the nearest value of the table's monotone part.
    std::vector<std::pair<float, std::uint16_t>> inv;
    for (std::uint16_t v = 0; v < hal::kRawDepthInvalid; ++v) {
      const float m = out.calibration.metres[v];
      if (!std::isfinite(m)) continue;
      if (!inv.empty() && m <= inv.back().first) break;
      inv.emplace_back(m, v);
    }
    const synth::DepthFrame f = synth::render(app::sim::demo_scene(), cam, 7);
    out.raw.assign(static_cast<std::size_t>(cam.width) * static_cast<std::size_t>(cam.height),
                   hal::kRawDepthInvalid);
    for (std::size_t i = 0; i < out.raw.size(); ++i) {
      const float z = f.depth[i];
      if (!(z > 0.0f) || inv.empty()) continue;
      auto it = std::lower_bound(inv.begin(), inv.end(), z, [](const auto& p, float v) { return p.first < v; });
      if (it == inv.end()) continue;
      if (it != inv.begin() && z - (it - 1)->first < it->first - z) --it;
      out.raw[i] = it->second;
    }
    return out;
  }();
  return r;
}

/// One frame every 33.3 ms of the ManualClock, from the rendered frame; faults on demand.
class FuzzDepthSource final : public hal::DepthSource {
 public:
  explicit FuzzDepthSource(const hal::Clock& clock) : clock_(clock), pixels_(rendered().raw) {}

  Status start() override {
    if (fail_next_start_) {
      fail_next_start_ = false;
      state_ = hal::SourceState::stopped;
      return Status(Errc::no_device, "fuzz: depth start fails");
    }
    state_ = hal::SourceState::streaming;
    held_ = false;
    next_ns_ = clock_.now_ns() + 5 * kMs;
    return {};
  }
  void stop() noexcept override {
    state_ = hal::SourceState::stopped;
    held_ = false;
  }
  Result<hal::DepthFrame> next_frame(int /*timeout_ms*/) override {
    if (state_ != hal::SourceState::streaming) return unexpected(Errc::unavailable, "not started");
    if (fail_ != Errc::ok) return unexpected(fail_, "fuzz: depth fault");
    const hal::MonoNs now = clock_.now_ns();
    if (stalled_) {
      next_ns_ = std::max(next_ns_, now);
      return unexpected(Errc::timeout, "fuzz: stall");
    }
    if (now < next_ns_) return unexpected(Errc::timeout, "no frame yet");
    if (held_) return unexpected(Errc::busy, "the slot is held");
    // Frames nobody took in time: the newest wins.
    const hal::MonoNs late = (now - next_ns_) / kPeriodNs;
    next_ns_ += late * kPeriodNs;
    const auto dropped = static_cast<std::uint32_t>(std::min<hal::MonoNs>(late, UINT32_MAX));
    hal::DepthFrame f;
    f.raw = pixels_;
    f.width = static_cast<std::uint32_t>(rendered().width);
    f.height = static_cast<std::uint32_t>(rendered().height);
    f.sequence = sequence_++;
    f.host_ns = next_ns_;
    f.lost_packets = lost_packets_;
    f.dropped_before = dropped;
    next_ns_ += kPeriodNs;
    held_ = true;
    last_host_ns_ = f.host_ns;
    ++delivered_;
    return f;
  }
  void release(const hal::DepthFrame&) noexcept override { held_ = false; }
  const hal::DepthCalibration& calibration() const noexcept override { return rendered().calibration; }
  hal::DepthStats stats() const noexcept override { return {}; }
  hal::SourceState state() const noexcept override { return state_; }

  void fail(Errc e) noexcept { fail_ = e; }
  void stall() noexcept { stalled_ = true; }
  void heal() noexcept {
    fail_ = Errc::ok;
    stalled_ = false;
  }
  void fail_next_start() noexcept { fail_next_start_ = true; }
  /// Frames claim `n` lost packets (above the daemon's limit they are skipped).
  void set_lost_packets(std::uint32_t n) noexcept { lost_packets_ = n; }
  /// A blank band of rows (a lost packet's hole) at `row` (toggles).
  void toggle_band(int row) {
    const int w = rendered().width, h = rendered().height;
    row = row % h;
    band_ = !band_;
    for (int v = row; v < std::min(h, row + 2); ++v) {
      for (int u = 0; u < w; ++u) {
        const std::size_t i = static_cast<std::size_t>(v) * static_cast<std::size_t>(w) + static_cast<std::size_t>(u);
        pixels_[i] = band_ ? hal::kRawDepthInvalid : rendered().raw[i];
      }
    }
  }
  bool held() const noexcept { return held_; }
  hal::MonoNs last_host_ns() const noexcept { return last_host_ns_; }
  std::uint64_t delivered() const noexcept { return delivered_; }
  static constexpr hal::MonoNs kPeriodNs = 33'366'700;

 private:
  const hal::Clock& clock_;
  std::vector<std::uint16_t> pixels_;
  hal::SourceState state_ = hal::SourceState::stopped;
  hal::MonoNs next_ns_ = 0;
  std::uint64_t sequence_ = 0;
  Errc fail_ = Errc::ok;
  bool stalled_ = false, fail_next_start_ = false, held_ = false, band_ = false;
  std::uint32_t lost_packets_ = 0;
  hal::MonoNs last_host_ns_ = -1;
  std::uint64_t delivered_ = 0;
};

void quiet(void*, app::Level, const char*) {}

bool finds(Command c) { return c == Command::locate || c == Command::track || c == Command::learn; }

bool final_state(RequestState s) {
  switch (s) {
    case RequestState::cancelled:
    case RequestState::estop:
    case RequestState::timeout:
    case RequestState::no_target:
    case RequestState::sensor_fault:
    case RequestState::store_failed: return true;
    default: return false;
  }
}

/// One input's world and the checks.
class Harness {
 public:
  Harness(const std::uint8_t* data, std::size_t size)
      : in_(data, size),
        depth_(clock_),
        gpio_(clock_),
        log_(&quiet, nullptr),
        shadow_(config_.ids, protocol::Receiver::Side::module),
        arm_rx_(config_.ids, protocol::Receiver::Side::controller) {
    const unsigned flags = in_.byte();
    config_.estop_line = "SQ_ESTOP";
    config_.led_line = "SQ_STATUS_LED";
    config_.camera_device.clear();
    config_.intrinsics_from_device = true;
    app::sim::sim_extrinsics(config_);
    // bit 0: the model file cannot be written (LEARN ends STORE_FAILED).
    models_path_ = fuzz::scratch_file("daemon-models.txt");
    ::unlink(models_path_.c_str());
    config_.models_path = (flags & 1) ? models_path_ + ".d/models.txt" : models_path_;
    // bit 1: the depth source cannot start.
    if (flags & 2) depth_.fail_next_start();
    FUZZ_CHECK(gpio_.open(board::reference_board()).ok());
    // bit 2: the e-stop is active from the start.
    if (flags & 4) set_estop(true);
    models_ = std::make_unique<app::ModelStore>(config_.models_path, config_.model_slots);
    (void)models_->load();
    app::Daemon::Io io{bus_.a(), depth_, &gpio_, clock_, watchdog_, log_, *models_};
    io.stage_hook = {&Harness::on_stage, this};
    daemon_ = std::make_unique<app::Daemon>(config_, io);
  }
  ~Harness() {
    daemon_.reset();
    ::unlink(models_path_.c_str());
    ::unlink((models_path_ + ".tmp").c_str());
  }

  void run() {
    FUZZ_CHECK(daemon_->start().ok());
    checkpoint(false);  // an e-stop scheduled before start() is seen by the first step
    for (int ops = 0; ops < kMaxOps && in_.remaining() > 0; ++ops) {
      if (steps_ >= kMaxSteps || daemon_->stats().frames_analysed >= kMaxAnalyses) break;
      const unsigned op = in_.byte();
      switch (op & 7) {
        case 0: step(); break;
        case 1: clock_.advance_ms(in_.u16() & 0x7FFF); break;
        case 2: run_ticks(); break;
        case 3: inject_alive(); step(); break;
        case 4: inject_request(); step(); break;
        case 5: inject_raw(); step(); break;
        case 6: set_estop(!estop_gpio_); break;
        case 7:
          if (fault()) step();
          break;
      }
    }
    daemon_->stop();
    if (std::getenv("SQPOSE_FUZZ_TRACE")) {  // what an input reached (for writing seeds)
      const app::DaemonStats& st = daemon_->stats();
      std::fprintf(stderr,
                   "daemon fuzz: %d steps, requests %llu refused %llu resends %llu results %llu analysed %llu "
                   "abandoned %llu stale %llu unsent %llu holed %llu skipped %llu stored %llu store_failed %llu "
                   "losses %llu tx_errors %llu state %s module %s\n",
                   steps_, (unsigned long long)st.requests, (unsigned long long)st.refused,
                   (unsigned long long)st.request_resends, (unsigned long long)st.results,
                   (unsigned long long)st.frames_analysed, (unsigned long long)st.analyses_abandoned,
                   (unsigned long long)st.frames_stale, (unsigned long long)st.results_unsent,
                   (unsigned long long)st.results_holed, (unsigned long long)st.frames_incomplete_skipped,
                   (unsigned long long)st.models_stored, (unsigned long long)st.models_store_failed,
                   (unsigned long long)st.controller_losses, (unsigned long long)st.tx_errors,
                   protocol::to_string(daemon_->request_state()), protocol::to_string(daemon_->module_state()));
    }
  }

 private:
  // ---- operations ----

  void step() {
    ++steps_;
    daemon_->step();
    checkpoint(true);
  }

  /// n ticks of k ms (each: advance, then step); bit 7 of k: AC_Alive IDLE every 100 ms.
  void run_ticks() {
    const int n = in_.byte();
    const unsigned kb = in_.byte();
    const int k = std::max(1, static_cast<int>(kb & 0x3F));
    for (int i = 0; i < n && steps_ < kMaxSteps && daemon_->stats().frames_analysed < kMaxAnalyses; ++i) {
      clock_.advance_ms(k);
      if ((kb & 0x80) && clock_.now_ns() >= next_alive_ns_) {
        next_alive_ns_ = clock_.now_ns() + 100 * kMs;
        protocol::Alive a{protocol::ArmState::idle, true, false};
        deliver(protocol::encode(config_.ids, a, tx_.next(protocol::Offset::alive)));
      }
      step();
    }
  }

  std::uint8_t counter(protocol::Offset o) {
    const unsigned c = in_.byte();
    return c < 0x80 ? tx_.next(o) : static_cast<std::uint8_t>(c & 0x0F);
  }

  void inject_alive() {
    protocol::Alive a;
    const unsigned s = in_.byte();
    a.arm_state = static_cast<protocol::ArmState>(s % 5);
    a.motion_enabled = (s >> 3) & 1;
    a.camera_on_arm = (s >> 4) & 1;
    deliver(protocol::encode(config_.ids, a, counter(protocol::Offset::alive)));
  }

  void inject_request() {
    protocol::PoseRequest r;
    r.request_id = in_.byte();
    r.command = static_cast<Command>(in_.byte() % 7);  // 6: an unknown command
    r.target_class = static_cast<std::uint8_t>(in_.byte() % 11);
    const unsigned sel = in_.byte();
    r.frame = static_cast<protocol::FrameSel>(sel & 1);
    r.select = static_cast<protocol::SelectMode>((sel >> 1) & 3);  // 3: unknown
    r.timeout_ms = static_cast<std::uint16_t>(in_.u16());
    deliver(protocol::encode(config_.ids, r, counter(protocol::Offset::request)));
  }

  void inject_raw() {
    const unsigned id = in_.u16();
    hal::RawCanFrame f;
    // Mostly standard identifiers near the protocol's block; sometimes any flag.
    switch (id >> 14) {
      case 0: f.can_id = config_.ids.base + (id & 0x0F); break;
      case 1: f.can_id = id & 0x7FF; break;
      case 2: f.can_id = (id & 0x1FFF) | ((id & 0x2000) ? hal::RawCanFrame::kEffFlag : hal::RawCanFrame::kRtrFlag); break;
      default: f.can_id = hal::RawCanFrame::kErrFlag | (id & 0x1FF); break;
    }
    const unsigned len = in_.byte();
    f.len = static_cast<std::uint8_t>((len & 0x80) ? (len & 0x0F) : 8);
    for (auto& b : f.data) b = in_.byte();
    deliver(f);
  }

  void set_estop(bool on) {
    // The daemon takes at most 16 edges per service: no more may wait for one.
    if (toggles_pending_ >= 8) return;
    if (!gpio_.schedule("SQ_ESTOP", on, clock_.now_ns()).ok()) return;
    ++toggles_pending_;
    estop_gpio_ = on;
  }

  /// \return true when it delivered a frame (the segment's one).
  bool fault() {
    const unsigned k = in_.byte();
    switch (k % 10) {
      case 0: depth_.fail(Errc::io); break;
      case 1: depth_.fail(Errc::no_device); break;
      case 2: depth_.stall(); break;
      case 3: depth_.heal(); break;
      case 4: depth_.set_lost_packets(in_.byte() % 40); break;
      case 5: depth_.toggle_band(static_cast<int>(in_.byte())); break;
      case 6: depth_.fail_next_start(); break;
      case 7: tx_full_ = !tx_full_; bus_.a().set_tx_full(tx_full_); break;
      case 8: bus_.a().fail_next_send((k & 0x10) ? Errc::io : Errc::busy); break;
      case 9: {
        hal::RawCanFrame e;
        e.can_id = hal::RawCanFrame::kErrFlag | ((k & 0x10) ? hal::can_error::kRestarted : hal::can_error::kBusOff);
        e.len = 8;
        deliver(e);
        return true;
      }
    }
    return false;
  }

  // ---- the controller's frames: at most one per checkpoint segment ----

  void deliver(const CanFrame& f) {
    hal::RawCanFrame raw;
    raw.can_id = f.id;
    raw.len = f.dlc;
    raw.data = f.data;
    deliver(raw);
  }

  void deliver(const hal::RawCanFrame& raw) {
    FUZZ_CHECK(!pending_);
    bus_.a().inject(raw);
    pending_ = true;
    // What the daemon's link and receiver will make of it (mock_can_bus.cpp, then
    // protocol::Receiver), so the segment's message is known exactly.
    msg_.reset();
    if (raw.can_id & hal::RawCanFrame::kErrFlag) return;
    if ((raw.can_id & (hal::RawCanFrame::kEffFlag | hal::RawCanFrame::kRtrFlag)) || raw.can_id > 0x7FF || raw.len > 8) {
      return;
    }
    const auto id = static_cast<std::uint16_t>(raw.can_id);
    if ((id & 0x7F8) != config_.ids.base) return;  // the daemon's filter
    CanFrame f;
    f.id = id;
    f.dlc = raw.len;
    for (std::uint8_t i = 0; i < raw.len; ++i) f.data[i] = raw.data[i];
    const auto o = shadow_.accept(f);
    if (!o.ok()) return;
    msg_ = o.message;
    msg_new_ = false;
    if (o.message.kind == Kind::request) {
      // on_request(): the same id as the last one answered is a resend.
      const std::uint8_t rid = o.message.request.request_id;
      msg_new_ = !(have_last_id_ && rid == last_id_);
      have_last_id_ = true;
      last_id_ = rid;
    }
  }

  // ---- inside an analysis ----

  static void on_stage(void* self, app::Stage) { static_cast<Harness*>(self)->in_stage(); }

  void in_stage() {
    checkpoint(false);
    for (int i = 0; i < kMaxHookOps && in_.remaining() > 0; ++i) {
      if (!(in_.data()[0] & 0x80)) return;  // not meant for inside an analysis
      const unsigned op = in_.byte();
      switch (op & 7) {
        case 0: return;
        case 1: clock_.advance_ms(in_.u16() & 0x7FFF); break;
        case 2: clock_.advance_ms((in_.byte() % 64) * std::max(1u, in_.byte() & 0x3Fu)); return;
        case 3: inject_alive(); return;
        case 4: inject_request(); return;
        case 5: inject_raw(); return;
        case 6: set_estop(!estop_gpio_); break;
        case 7:
          if (fault()) return;
          break;
      }
    }
  }

  // ---- the checks ----

  /// Everything the daemon sent since the last checkpoint, and its state now.
  /// `step_end`: after a whole step (module state and faults are up to date).
  void checkpoint(bool step_end) {
    const app::DaemonStats& st = daemon_->stats();
    // The segment's controller frame has been processed: the shadow receiver agrees.
    const protocol::ReceiverStats& a = daemon_->rx_stats();
    const protocol::ReceiverStats& b = shadow_.stats();
    FUZZ_CHECK(a.accepted == b.accepted && a.lost == b.lost && a.foreign_id == b.foreign_id &&
               a.unexpected_id == b.unexpected_id && a.bad_dlc == b.bad_dlc && a.bad_crc == b.bad_crc &&
               a.duplicate == b.duplicate && a.sequence == b.sequence);
    FUZZ_CHECK(bus_.a().queued() == 0);
    // The daemon re-synchronises its receiver when it declares the controller lost (after
    // the segment's frame was processed): so does the shadow.
    if (st.controller_losses != losses_) shadow_.resync();
    losses_ = st.controller_losses;
    const bool tx_failed = st.tx_errors != tx_errors_;
    tx_errors_ = st.tx_errors;
    const hal::MonoNs now = clock_.now_ns();

    // What the message did (it is processed first in the segment, before anything the
    // segment sends except the e-stop's end of a running request).
    bool accepted_ack_ok = false;
    bool cancelled_now = false;
    if (pending_ && msg_ && msg_->kind == Kind::alive) arm_estop_ = msg_->alive.arm_state == protocol::ArmState::estop;
    const bool estop_any = estop_gpio_ || arm_estop_ || estop_arm_before_;
    bool msg_accepted = false;
    protocol::PoseRequest req{};
    if (pending_ && msg_ && msg_->kind == Kind::request && msg_new_) {
      req = msg_->request;
      const std::uint64_t d = st.requests - requests_;
      FUZZ_CHECK(d <= 1);
      msg_accepted = d == 1;
      if (msg_accepted) {
        FUZZ_CHECK(req.command == Command::cancel || req.command == Command::clear_faults || finds(req.command));
        FUZZ_CHECK(!estop_any || !finds(req.command));
        accepted_ack_ok = req.command != Command::cancel;
        cancelled_now = req.command == Command::cancel;
      }
    } else {
      FUZZ_CHECK(st.requests == requests_);
    }
    requests_ = st.requests;

    // The e-stop's end of a running request may precede the message's processing.
    std::size_t i = 0;
    drain();
    if (!out_.empty() && run_ && out_[0].kind == Kind::status && out_[0].status.result_tag == 0 &&
        out_[0].status.state == RequestState::estop) {
      FUZZ_CHECK(out_[0].status.request_id == run_->id);
      run_.reset();
      i = 1;
    }
    if (msg_accepted && finds(req.command)) {
      FUZZ_CHECK(!run_);  // BUSY otherwise
      run_ = Run{req.request_id, req.command, req.target_class, now,
                 now + (req.timeout_ms ? req.timeout_ms : config_.default_result_timeout_ms) * kMs};
    }
    if (cancelled_now) run_.reset();

    int data_seen = 0;
    std::uint8_t data_tag = 0;
    for (; i < out_.size(); ++i) {
      const protocol::Message& m = out_[i];
      if (m.kind != Kind::status) {
        // Data frames: only the four parts of one commit, in order, with one tag.
        FUZZ_CHECK(run_.has_value());
        FUZZ_CHECK(!estop_any && !estop_gpio_);
        FUZZ_CHECK(m.tag >= 1 && m.tag <= 15);
        FUZZ_CHECK(static_cast<int>(m.kind) == static_cast<int>(Kind::position) + data_seen);
        if (data_seen == 0) data_tag = m.tag;
        FUZZ_CHECK(m.tag == data_tag);
        ++data_seen;
        continue;
      }
      const protocol::StatusMsg& s = m.status;
      if (s.result_tag != 0) {
        // A commit.
        FUZZ_CHECK(s.state == RequestState::result_ready);
        FUZZ_CHECK(data_seen == 4 && data_tag == s.result_tag);
        FUZZ_CHECK(run_.has_value());
        FUZZ_CHECK(s.request_id == run_->id);
        FUZZ_CHECK(!estop_any && !estop_gpio_);
        FUZZ_CHECK(s.object_class == run_->target_class);
        FUZZ_CHECK(depth_.last_host_ns() >= run_->accepted_ns);  // never a frame from before
        if (run_->command != Command::track) {
          FUZZ_CHECK(now < run_->deadline_ns);
          run_.reset();  // once
        }
        data_seen = 0;
        continue;
      }
      // A data frame run not followed by its commit: only when a transmission failed.
      FUZZ_CHECK(data_seen == 0 || tx_failed);
      data_seen = 0;
      switch (s.state) {
        case RequestState::accepted:
          FUZZ_CHECK(accepted_ack_ok && s.request_id == req.request_id);
          accepted_ack_ok = false;  // once
          break;
        case RequestState::in_progress:
          FUZZ_CHECK(run_.has_value() && s.request_id == run_->id);
          break;
        default:
          if (final_state(s.state)) {
            FUZZ_CHECK(!run_ || s.request_id == run_->id);
            run_.reset();
          }
          break;
      }
    }
    FUZZ_CHECK(data_seen == 0 || tx_failed);
    out_.clear();

    // The daemon's own view agrees with what went out.
    const bool running = daemon_->request_running();
    if (!running && run_ && tx_failed) run_.reset();  // its final status was not transmitted
    FUZZ_CHECK(running == run_.has_value());
    const RequestState rs = daemon_->request_state();
    if (running) {
      FUZZ_CHECK(rs == RequestState::in_progress);
    } else {
      FUZZ_CHECK(rs != RequestState::in_progress && rs != RequestState::accepted);
    }
    if (step_end) {
      const std::uint8_t f = daemon_->faults();
      FUZZ_CHECK(((f & protocol::fault::estop) != 0) == (estop_gpio_ || arm_estop_));
      FUZZ_CHECK((daemon_->module_state() == protocol::ModuleState::fault) == ((f & protocol::fault::depth_sensor) != 0));
    }
    estop_arm_before_ = arm_estop_;
    toggles_pending_ = 0;  // the segment's service took them
    pending_ = false;
    msg_.reset();
  }

  /// Every PM frame since the last look: identifier, DLC, CRC, counter, decoded.
  void drain() {
    FUZZ_CHECK(bus_.b().stats().rx_overflow == 0);
    for (;;) {
      auto f = bus_.b().receive(0);
      if (!f) break;
      FUZZ_CHECK(f->dlc == protocol::kDlc);
      const unsigned off = f->id - config_.ids.base;
      FUZZ_CHECK(f->id >= config_.ids.base && off >= 0x8 && off <= 0xC);
      CanFrame p;
      p.id = f->id;
      p.dlc = f->dlc;
      p.data = f->data;
      auto m = protocol::decode(config_.ids, p);
      FUZZ_CHECK(m.has_value());
      FUZZ_CHECK(m->counter == (next_counter_[off] & 0x0F));
      ++next_counter_[off];
      const auto o = arm_rx_.accept(p);
      FUZZ_CHECK(o.ok());
      out_.push_back(*m);
    }
  }

  struct Run {
    std::uint8_t id;
    Command command;
    std::uint8_t target_class;
    hal::MonoNs accepted_ns;
    hal::MonoNs deadline_ns;
  };

  FuzzInput in_;
  app::Config config_;
  hal::ManualClock clock_{1'000'000'000};
  hal::MockCanBus bus_;
  FuzzDepthSource depth_;
  board::MockGpio gpio_;
  app::NullWatchdog watchdog_;
  app::Log log_;
  std::string models_path_;
  std::unique_ptr<app::ModelStore> models_;
  std::unique_ptr<app::Daemon> daemon_;

  protocol::TxCounters tx_;
  hal::MonoNs next_alive_ns_ = 0;
  int steps_ = 0;
  int toggles_pending_ = 0;
  bool tx_full_ = false;

  // the model
  protocol::Receiver shadow_;    ///< the daemon's receiver, replayed
  protocol::Receiver arm_rx_;    ///< the arm's receiver of the PM frames
  bool pending_ = false;
  std::optional<protocol::Message> msg_;
  bool msg_new_ = false;
  bool have_last_id_ = false;
  std::uint8_t last_id_ = 0;
  bool estop_gpio_ = false, arm_estop_ = false, estop_arm_before_ = false;
  std::uint64_t requests_ = 0, tx_errors_ = 0, losses_ = 0;
  std::optional<Run> run_;
  std::array<unsigned, 16> next_counter_{};
  std::vector<protocol::Message> out_;
};

}  // namespace

extern "C" int LLVMFuzzerTestOneInput(const std::uint8_t* data, std::size_t size) {
  (void)rendered();
  Harness h(data, size);
  h.run();
  return 0;
}
