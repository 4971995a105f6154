// SPDX-License-Identifier: BSD-3-Clause
// The CAN protocol between the arm controller (AC) and sqpose, the perception module (PM):
// message identifiers, the byte layout of every message, CRC-8/SAE-J1850, alive counters
// and their acceptance rules, and the assembly of a result from its tagged frames and the
// status frame that commits it. docs/can-protocol.md is the specification (with test
// vectors that tests/core/protocol checks) and docs/sqpose.dbc the same layout for bus tools.
//
// Used by the daemon (firmware_app), by the simulated arm controller and by the host tool.
// Pure bytes in, bytes out: no OS, no I/O, no allocation, no exceptions. Frames are core's
// CanFrame, the type the HAL's CanLink carries, so nothing converts between bus and codec.
// Physical values are SI (metres, radians, seconds as ns) in ObjectResult and in the
// arguments of the scale functions below; scaled integers exist only in the wire structs
// (PoseRequest, StatusMsg) and inside encode/decode. Every scale of the protocol is named
// here once.
#pragma once

#include <array>
#include <cstdint>
#include <span>

#include "sqpose/core/can_frame.hpp"
#include "sqpose/core/status.hpp"
#include "sqpose/core/types.hpp"

namespace sqpose::protocol {

inline constexpr std::uint8_t kProtocolVersion = 1;
inline constexpr std::uint16_t kDefaultBaseId = 0x680;
inline constexpr std::uint8_t kDlc = 8;

/// Cyclic and timing constants of the protocol (ms). The daemon's configuration may
/// change the PM-side ones; these are the documented defaults.
inline constexpr int kStatusPeriodMs = 100;        ///< PM_Status, cyclic
inline constexpr int kAlivePeriodMs = 100;         ///< AC_Alive, cyclic
inline constexpr int kControllerLostMs = 300;      ///< PM: no valid AC_Alive for this long
inline constexpr int kAckDeadlineMs = 20;          ///< PM_Status echo after a request
inline constexpr int kCommitWindowMs = 20;         ///< data frames at most this before the commit
inline constexpr int kDefaultResultTimeoutMs = 1000;  ///< TimeoutMs = 0 means this
inline constexpr int kRequestRetryMs = 50;         ///< AC resends after this without an echo
inline constexpr int kMaxRequestRetries = 3;

/// Receive filter of one side: (id & kHalfBlockMask) == the first identifier of the half
/// it receives, base for the AC's messages (base .. base + 7, the PM's filter), base + 8
/// for the PM's (base + 8 .. base + 15, the AC's filter).
inline constexpr std::uint16_t kHalfBlockMask = 0x7F8;

/// Where each message sits in the block of 16 identifiers starting at the base.
enum class Offset : std::uint8_t {
  request = 0x0,      ///< AC_PoseRequest
  alive = 0x1,        ///< AC_Alive
  status = 0x8,       ///< PM_Status
  position = 0x9,     ///< PM_ObjPosition
  orientation = 0xA,  ///< PM_ObjOrientation
  size = 0xB,         ///< PM_ObjSize
  shape = 0xC,        ///< PM_ObjShapeQuality
};

/// The identifiers of one installation: base + offset. The base is a multiple of 16 in
/// [0x010, 0x7F0] (a whole block of 11-bit identifiers).
struct MessageIds {
  std::uint16_t base = kDefaultBaseId;
  constexpr std::uint16_t id(Offset o) const noexcept {
    return static_cast<std::uint16_t>(base + static_cast<std::uint16_t>(o));
  }
  /// Ok, or Errc::invalid_argument ("CAN base id must be a multiple of 0x10 in 0x010..0x7F0").
  Status validate() const noexcept;
};

// ---- CRC ----

/// CRC-8/SAE-J1850: poly 0x1D, init 0xFF, no reflection, xorout 0xFF
/// (check value over "123456789": 0x4B).
std::uint8_t crc8_sae_j1850(std::span<const std::uint8_t> bytes) noexcept;
/// The CRC of a frame (byte 0): over the identifier's low byte, its high byte, then data
/// bytes 1..7. The identifier acts as the data id: a payload under a wrong id fails.
std::uint8_t frame_crc(std::uint16_t id, const std::array<std::uint8_t, 8>& data) noexcept;

// ---- enumerations (values are the wire values) ----

enum class Command : std::uint8_t { none = 0, locate = 1, track = 2, cancel = 3, learn = 4, clear_faults = 5 };
enum class FrameSel : std::uint8_t { camera = 0, robot_base = 1 };
enum class SelectMode : std::uint8_t { nearest = 0, largest = 1, most_confident = 2 };
enum class ArmState : std::uint8_t { init = 0, idle = 1, moving = 2, fault = 3, estop = 4 };
enum class RequestState : std::uint8_t {
  idle = 0,          ///< no request yet, or after CLEAR_FAULTS
  accepted = 1,      ///< the ack of LOCATE / TRACK / LEARN / CLEAR_FAULTS
  busy = 2,          ///< refused: another LOCATE / TRACK / LEARN is running (CANCEL it first)
  invalid = 3,       ///< refused: malformed request (command, request id, class, mode)
  in_progress = 4,   ///< capturing and fitting (cyclic status while a request runs)
  result_ready = 5,  ///< a result was committed (the commit carries ResultTag != 0)
  no_target = 6,     ///< frames were analysed until the deadline, no object matched
  timeout = 7,       ///< no usable frame before the deadline
  cancelled = 8,     ///< by CANCEL, or TRACK stopped because the controller was lost
  sensor_fault = 9,  ///< the depth sensor failed while the request ran (or before it)
  estop = 10,        ///< stopped or refused because the e-stop is active
  store_failed = 11, ///< LEARN: the model slot could not be persisted (disk full, I/O); the slot is unchanged
};
enum class ModuleState : std::uint8_t { boot = 0, ready = 1, degraded = 2, fault = 3 };

/// PM_Status FaultFlags (4 bits).
namespace fault {
inline constexpr std::uint8_t depth_sensor = 1u << 0;     ///< no frames / device error
inline constexpr std::uint8_t camera = 1u << 1;           ///< the colour camera failed
inline constexpr std::uint8_t controller_lost = 1u << 2;  ///< no valid AC_Alive for 300 ms
inline constexpr std::uint8_t estop = 1u << 3;            ///< e-stop input or ArmState ESTOP
inline constexpr std::uint8_t all = depth_sensor | camera | controller_lost | estop;  ///< the 4 bits
}  // namespace fault

const char* to_string(Command c) noexcept;
const char* to_string(RequestState s) noexcept;
const char* to_string(ModuleState s) noexcept;
const char* to_string(ArmState s) noexcept;

// ---- messages (wire-level values, already scaled where the protocol scales) ----

/// AC_PoseRequest (base + 0).
struct PoseRequest {
  std::uint8_t request_id = 0;  ///< 1..255, new per request; a resend repeats it
  Command command = Command::none;
  std::uint8_t target_class = 0;  ///< 0 = any object, k = learned model slot k
  FrameSel frame = FrameSel::camera;
  SelectMode select = SelectMode::nearest;
  std::uint16_t timeout_ms = 0;  ///< result deadline from the ack; 0 = 1000 ms
};
/// Ok or Errc::invalid_argument naming the field: request id 0, unknown command or select
/// mode, a class above max_class (LOCATE/TRACK/LEARN; LEARN also needs class >= 1).
Status validate(const PoseRequest& r, std::uint8_t max_class) noexcept;

/// AC_Alive (base + 1).
struct Alive {
  ArmState arm_state = ArmState::init;
  bool motion_enabled = false;
  bool camera_on_arm = false;
};

/// PM_Status (base + 8).
struct StatusMsg {
  std::uint8_t result_tag = 0;  ///< != 0 only in the frame that commits result `tag`
  std::uint8_t request_id = 0;  ///< of the request the state belongs to
  RequestState state = RequestState::idle;
  ModuleState module = ModuleState::boot;
  std::uint8_t faults = 0;      ///< fault:: bits
  std::uint8_t confidence = 0;  ///< x 0.5 % (0..200): encode_confidence()
  std::uint8_t object_class = 0;  ///< model slot matched (0: none / any)
  std::uint8_t age_4ms = 0;     ///< capture -> this frame's transmission: encode_result_age()
};

/// The physical content of one result (what the four data frames carry).
struct ObjectResult {
  Vec3d position{0, 0, 0};   ///< superquadric centre (m)
  Vec3d rpy{0, 0, 0};        ///< roll, pitch, yaw (rad): R = Rz(yaw) Ry(pitch) Rx(roll)
  Vec3d semi_axes{0, 0, 0};  ///< a1, a2, a3 (m)
  double e1 = 1, e2 = 1;
  double fit_rms = 0;        ///< RMS radial distance of the object's points to the surface (m)
  std::uint8_t objects_seen = 0;  ///< objects found in the frame (255 = 255 or more)
  std::uint16_t points_used = 0;  ///< points of the object (65535 = 65535 or more)
};

// ---- scales of PM_Status (docs/can-protocol.md) ----

/// Confidence falls linearly from 1 at FitRms 0 to 0 at this FitRms (m).
inline constexpr double kConfidenceZeroFitRmsM = 0.010;
/// PM_Status Confidence of 100 % (it counts in steps of 0.5 %).
inline constexpr std::uint8_t kConfidenceFull = 200;
/// PM_Status ResultAge unit (4 ms); 255 units mean 1020 ms or more.
inline constexpr std::int64_t kResultAgeUnitNs = 4'000'000;
/// Result tags run 1, 2, ..., kMaxResultTag, then 1 again; 0 means "commits nothing".
inline constexpr std::uint8_t kMaxResultTag = 15;

/// The protocol's confidence of a fit: max(0, 1 - FitRms / 10 mm), at most 1 (a heuristic
/// of the residual, not a probability). fit_rms_m in metres.
double confidence_from_fit_rms(double fit_rms_m) noexcept;
/// Confidence in [0, 1] as PM_Status carries it (0..200, x 0.5 %, rounded); outside the
/// range it saturates, NaN is 0.
std::uint8_t encode_confidence(double confidence) noexcept;
/// The time from a depth frame's capture to a frame's transmission (ns) as PM_Status
/// carries it: whole 4 ms units, 0..255 (negative ages are 0).
std::uint8_t encode_result_age(std::int64_t age_ns) noexcept;
/// The tag of the result after the one tagged `tag` (0: none yet): 1..kMaxResultTag in turn.
constexpr std::uint8_t next_result_tag(std::uint8_t tag) noexcept {
  return static_cast<std::uint8_t>(tag % kMaxResultTag + 1);
}

/// Roll, pitch, yaw of a rotation matrix (R = Rz(yaw) Ry(pitch) Rx(roll); pitch in
/// [-pi/2, pi/2]; at the gimbal lock roll is 0) and back.
Vec3d rpy_from_matrix(const Mat3d& R) noexcept;
Mat3d matrix_from_rpy(const Vec3d& rpy) noexcept;

// ---- encode / decode ----

/// Encoders fill bytes 1..7 (counter in byte 1 bits 0..3, tag in bits 4..7 where the
/// message has one) and the CRC in byte 0. Values beyond a field's range saturate;
/// non-finite values encode as 0 (the daemon never sends them: it checks first).
CanFrame encode(const MessageIds& ids, const PoseRequest& m, std::uint8_t counter) noexcept;
CanFrame encode(const MessageIds& ids, const Alive& m, std::uint8_t counter) noexcept;
CanFrame encode(const MessageIds& ids, const StatusMsg& m, std::uint8_t counter) noexcept;
/// The four data frames of a result, in order position, orientation, size, shape.
std::array<CanFrame, 4> encode_result(const MessageIds& ids, const ObjectResult& r, std::uint8_t tag,
                                   std::span<const std::uint8_t, 4> counters) noexcept;

/// Which message a frame is, by identifier.
enum class Kind : std::uint8_t { request, alive, status, position, orientation, size, shape };
inline constexpr std::size_t kKinds = 7;

/// A decoded frame. Only the member of `kind` is meaningful. Data frames fill the part of
/// `result` they carry.
struct Message {
  Kind kind = Kind::request;
  std::uint8_t counter = 0;
  std::uint8_t tag = 0;  ///< data frames and PM_Status (its ResultTag)
  PoseRequest request{};
  Alive alive{};
  StatusMsg status{};
  ObjectResult result{};
};

/// Why a frame was not accepted. Every frame given to a Receiver lands in exactly one
/// counter of ReceiverStats.
enum class Reject : std::uint8_t {
  none = 0,
  foreign_id,      ///< outside the protocol's block of 16 identifiers
  unexpected_id,   ///< in the block, but not a message this side receives
  bad_dlc,         ///< DLC other than 8
  bad_crc,         ///< CRC mismatch (corruption, or a payload under the wrong id)
  duplicate,       ///< same alive counter as the last accepted frame of that id
  sequence,        ///< counter jumped back or ahead by more than 3: stale or replayed
};
const char* to_string(Reject r) noexcept;

/// Decodes a frame's fields by identifier, without checks (CRC, counter): for bus
/// monitors that show everything. \return Errc::not_found for an id outside the block's
/// seven messages, Errc::invalid_argument for DLC != 8.
Result<Message> decode(const MessageIds& ids, const CanFrame& f) noexcept;

// ---- alive counters ----

/// Acceptance of a 4-bit alive counter (per identifier) on the receiving side:
///   first frame ever              -> accepted, synchronises
///   delta 1                       -> accepted
///   delta 2..3                    -> accepted, delta - 1 frames counted as lost
///   delta 0                       -> duplicate, dropped
///   delta 4..15 (incl. backwards) -> sequence error, dropped; the next frame must
///                                    follow it with delta 1 to be accepted (re-sync:
///                                    two consecutive frames)
class CounterCheck {
 public:
  enum class Verdict : std::uint8_t { accepted, accepted_with_loss, duplicate, sequence };
  Verdict check(std::uint8_t counter) noexcept;
  std::uint8_t last_lost() const noexcept { return last_lost_; }
  void reset() noexcept { synced_ = false; }

 private:
  bool synced_ = false;
  std::uint8_t last_ = 0;
  std::uint8_t last_lost_ = 0;
};

/// Per-identifier transmit counters: 0, 1, ..., 15, 0, ... for every frame sent
/// (resends included).
class TxCounters {
 public:
  /// The counter for the next frame of `o`, used.
  std::uint8_t next(Offset o) noexcept { return counters_[static_cast<std::size_t>(o)]++ & 0x0F; }
  /// The counter the next frame of `o` carries, not yet used: a sender that may fail to
  /// transmit encodes with peek() and calls advance() once the frame went out.
  std::uint8_t peek(Offset o) const noexcept { return counters_[static_cast<std::size_t>(o)] & 0x0F; }
  void advance(Offset o) noexcept { ++counters_[static_cast<std::size_t>(o)]; }

 private:
  std::array<std::uint8_t, 16> counters_{};
};

struct ReceiverStats {
  std::uint64_t accepted = 0;
  std::uint64_t lost = 0;  ///< frames missing in accepted counter gaps (2..3)
  std::uint64_t foreign_id = 0, unexpected_id = 0, bad_dlc = 0, bad_crc = 0, duplicate = 0,
                sequence = 0;
  std::uint64_t rejected() const noexcept {
    return foreign_id + unexpected_id + bad_dlc + bad_crc + duplicate + sequence;
  }
};

/// The checks every received frame goes through, in this order: identifier, DLC, CRC,
/// alive counter. One per side: the PM accepts AC messages, the AC accepts PM messages.
class Receiver {
 public:
  enum class Side : std::uint8_t { module, controller };
  Receiver(MessageIds ids, Side side) noexcept : ids_(ids), side_(side) {}

  struct Outcome {
    Reject reject = Reject::none;
    Message message{};
    bool ok() const noexcept { return reject == Reject::none; }
  };
  Outcome accept(const CanFrame& f) noexcept;

  const ReceiverStats& stats() const noexcept { return stats_; }
  /// Forget the counters' history (e.g. after the peer was lost: it may have restarted).
  void resync() noexcept;

 private:
  MessageIds ids_;
  Side side_;
  std::array<CounterCheck, kKinds> counters_{};
  ReceiverStats stats_{};
};

// ---- result assembly on the controller's side ----

/// A result the controller may use: all four data frames of one tag, each accepted,
/// received at most kCommitWindowMs before the PM_Status that committed them.
struct CommittedResult {
  std::uint8_t tag = 0;
  StatusMsg status{};
  ObjectResult result{};
  std::int64_t commit_ns = 0;  ///< when the commit was received (the receiver's clock)
  /// When the depth frame was captured, on the receiver's clock: commit_ns - age.
  std::int64_t capture_ns = 0;
};

/// Collects accepted data frames by tag and releases a result only on its commit.
class ResultAssembler {
 public:
  /// Feeds one accepted message received at now_ns. \return true when `msg` committed a
  /// complete result (then `out` holds it).
  bool feed(const Message& msg, std::int64_t now_ns, CommittedResult& out) noexcept;
  std::uint64_t committed() const noexcept { return committed_; }
  /// Commits whose data frames were missing, of another tag or too old: not delivered.
  std::uint64_t incomplete() const noexcept { return incomplete_; }

 private:
  struct Part {
    bool present = false;
    std::uint8_t tag = 0;
    std::int64_t at_ns = 0;
  };
  std::array<Part, 4> parts_{};
  ObjectResult pending_{};
  std::uint64_t committed_ = 0, incomplete_ = 0;
};

}  // namespace sqpose::protocol
