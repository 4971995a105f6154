// SPDX-License-Identifier: BSD-3-Clause
// The arm protocol codec: see arm_protocol.hpp and docs/can-protocol.md.
#include "sqpose/core/protocol/arm_protocol.hpp"

#include <algorithm>
#include <cmath>
#include <limits>
#include <numbers>

namespace sqpose::protocol {
namespace {

constexpr double kDeg = std::numbers::pi / 180.0;

/// round(v / unit), saturated to [lo, hi]; non-finite -> 0.
template <typename T>
T scaled(double v, double unit, double lo = std::numeric_limits<T>::min(),
         double hi = std::numeric_limits<T>::max()) noexcept {
  if (!std::isfinite(v)) return T{0};
  double q = std::round(v / unit);
  if (q < lo) q = lo;
  if (q > hi) q = hi;
  return static_cast<T>(q);
}

void put_u16(std::array<std::uint8_t, 8>& d, int at, std::uint16_t v) noexcept {
  d[static_cast<std::size_t>(at)] = static_cast<std::uint8_t>(v & 0xFF);
  d[static_cast<std::size_t>(at) + 1] = static_cast<std::uint8_t>(v >> 8);
}
std::uint16_t get_u16(const std::array<std::uint8_t, 8>& d, int at) noexcept {
  return static_cast<std::uint16_t>(d[static_cast<std::size_t>(at)] |
                                    (d[static_cast<std::size_t>(at) + 1] << 8));
}
std::int16_t get_i16(const std::array<std::uint8_t, 8>& d, int at) noexcept {
  return static_cast<std::int16_t>(get_u16(d, at));
}

CanFrame finish(std::uint16_t id, std::array<std::uint8_t, 8> d, std::uint8_t counter,
             std::uint8_t tag) noexcept {
  d[1] = static_cast<std::uint8_t>((counter & 0x0F) | ((tag & 0x0F) << 4));
  d[0] = frame_crc(id, d);
  return CanFrame{id, kDlc, d};
}

std::size_t part_index(Kind k) noexcept {
  return static_cast<std::size_t>(k) - static_cast<std::size_t>(Kind::position);
}

}  // namespace

Status MessageIds::validate() const noexcept {
  if (base < 0x010 || base > 0x7F0 || (base & 0x0F) != 0) {
    return Status(Errc::invalid_argument, "CAN base id must be a multiple of 0x10 in 0x010..0x7F0");
  }
  return {};
}

std::uint8_t crc8_sae_j1850(std::span<const std::uint8_t> bytes) noexcept {
  std::uint8_t crc = 0xFF;
  for (const std::uint8_t b : bytes) {
    crc ^= b;
    for (int i = 0; i < 8; ++i) {
      crc = (crc & 0x80) ? static_cast<std::uint8_t>((crc << 1) ^ 0x1D)
                         : static_cast<std::uint8_t>(crc << 1);
    }
  }
  return static_cast<std::uint8_t>(crc ^ 0xFF);
}

std::uint8_t frame_crc(std::uint16_t id, const std::array<std::uint8_t, 8>& data) noexcept {
  std::array<std::uint8_t, 9> buf{};
  buf[0] = static_cast<std::uint8_t>(id & 0xFF);
  buf[1] = static_cast<std::uint8_t>(id >> 8);
  for (std::size_t i = 1; i < 8; ++i) buf[i + 1] = data[i];
  return crc8_sae_j1850(buf);
}

const char* to_string(Command c) noexcept {
  switch (c) {
    case Command::none: return "NONE";
    case Command::locate: return "LOCATE";
    case Command::track: return "TRACK";
    case Command::cancel: return "CANCEL";
    case Command::learn: return "LEARN";
    case Command::clear_faults: return "CLEAR_FAULTS";
  }
  return "UNKNOWN";
}

const char* to_string(RequestState s) noexcept {
  switch (s) {
    case RequestState::idle: return "IDLE";
    case RequestState::accepted: return "ACCEPTED";
    case RequestState::busy: return "BUSY";
    case RequestState::invalid: return "INVALID";
    case RequestState::in_progress: return "IN_PROGRESS";
    case RequestState::result_ready: return "RESULT_READY";
    case RequestState::no_target: return "NO_TARGET";
    case RequestState::timeout: return "TIMEOUT";
    case RequestState::cancelled: return "CANCELLED";
    case RequestState::sensor_fault: return "SENSOR_FAULT";
    case RequestState::estop: return "ESTOP";
    case RequestState::store_failed: return "STORE_FAILED";
  }
  return "UNKNOWN";
}

const char* to_string(ModuleState s) noexcept {
  switch (s) {
    case ModuleState::boot: return "BOOT";
    case ModuleState::ready: return "READY";
    case ModuleState::degraded: return "DEGRADED";
    case ModuleState::fault: return "FAULT";
  }
  return "UNKNOWN";
}

const char* to_string(ArmState s) noexcept {
  switch (s) {
    case ArmState::init: return "INIT";
    case ArmState::idle: return "IDLE";
    case ArmState::moving: return "MOVING";
    case ArmState::fault: return "FAULT";
    case ArmState::estop: return "ESTOP";
  }
  return "UNKNOWN";
}

const char* to_string(Reject r) noexcept {
  switch (r) {
    case Reject::none: return "accepted";
    case Reject::foreign_id: return "foreign id";
    case Reject::unexpected_id: return "unexpected id";
    case Reject::bad_dlc: return "bad DLC";
    case Reject::bad_crc: return "bad CRC";
    case Reject::duplicate: return "duplicate counter";
    case Reject::sequence: return "counter out of sequence";
  }
  return "unknown";
}

Status validate(const PoseRequest& r, std::uint8_t max_class) noexcept {
  if (r.request_id == 0) return Status(Errc::invalid_argument, "request id 0 (must be 1..255)");
  const auto c = static_cast<std::uint8_t>(r.command);
  if (c == 0 || c > static_cast<std::uint8_t>(Command::clear_faults)) {
    return Status(Errc::invalid_argument, "unknown command");
  }
  if (static_cast<std::uint8_t>(r.select) > static_cast<std::uint8_t>(SelectMode::most_confident)) {
    return Status(Errc::invalid_argument, "unknown select mode");
  }
  const bool finds = r.command == Command::locate || r.command == Command::track ||
                     r.command == Command::learn;
  if (finds && r.target_class > max_class) return Status(Errc::invalid_argument, "target class beyond the model slots");
  if (r.command == Command::learn && r.target_class == 0) {
    return Status(Errc::invalid_argument, "LEARN needs a model slot (target class >= 1)");
  }
  return {};
}

double confidence_from_fit_rms(double fit_rms_m) noexcept {
  return std::clamp(1.0 - fit_rms_m / kConfidenceZeroFitRmsM, 0.0, 1.0);
}

std::uint8_t encode_confidence(double confidence) noexcept {
  if (!(confidence > 0.0)) return 0;  // NaN too
  return static_cast<std::uint8_t>(std::lround(std::min(confidence, 1.0) * double{kConfidenceFull}));
}

std::uint8_t encode_result_age(std::int64_t age_ns) noexcept {
  return static_cast<std::uint8_t>(std::clamp<std::int64_t>(age_ns / kResultAgeUnitNs, 0, 255));
}

Vec3d rpy_from_matrix(const Mat3d& R) noexcept {
  // R = Rz(y) Ry(p) Rx(r): R20 = -sin p, R21 = cos p sin r, R22 = cos p cos r,
  // R10 = sin y cos p, R00 = cos y cos p.
  const double sp = -R(2, 0);
  if (std::abs(sp) >= 1.0 - 1e-12) {  // gimbal lock: roll folded into yaw
    const double pitch = sp > 0 ? std::numbers::pi / 2 : -std::numbers::pi / 2;
    const double yaw = std::atan2(-R(0, 1), R(1, 1));
    return {0.0, pitch, yaw};
  }
  return {std::atan2(R(2, 1), R(2, 2)), std::asin(sp), std::atan2(R(1, 0), R(0, 0))};
}

Mat3d matrix_from_rpy(const Vec3d& rpy) noexcept {
  const double cr = std::cos(rpy.x()), sr = std::sin(rpy.x());
  const double cp = std::cos(rpy.y()), sp = std::sin(rpy.y());
  const double cy = std::cos(rpy.z()), sy = std::sin(rpy.z());
  Mat3d R;
  R << cy * cp, cy * sp * sr - sy * cr, cy * sp * cr + sy * sr,  //
      sy * cp, sy * sp * sr + cy * cr, sy * sp * cr - cy * sr,   //
      -sp, cp * sr, cp * cr;
  return R;
}

CanFrame encode(const MessageIds& ids, const PoseRequest& m, std::uint8_t counter) noexcept {
  std::array<std::uint8_t, 8> d{};
  d[2] = m.request_id;
  d[3] = static_cast<std::uint8_t>(m.command);
  d[4] = m.target_class;
  d[5] = static_cast<std::uint8_t>((static_cast<std::uint8_t>(m.frame) & 0x01) |
                                   ((static_cast<std::uint8_t>(m.select) & 0x03) << 2));
  put_u16(d, 6, m.timeout_ms);
  return finish(ids.id(Offset::request), d, counter, 0);
}

CanFrame encode(const MessageIds& ids, const Alive& m, std::uint8_t counter) noexcept {
  std::array<std::uint8_t, 8> d{};
  d[2] = static_cast<std::uint8_t>(m.arm_state);
  d[3] = static_cast<std::uint8_t>((m.motion_enabled ? 1 : 0) | (m.camera_on_arm ? 2 : 0));
  return finish(ids.id(Offset::alive), d, counter, 0);
}

CanFrame encode(const MessageIds& ids, const StatusMsg& m, std::uint8_t counter) noexcept {
  std::array<std::uint8_t, 8> d{};
  d[2] = m.request_id;
  d[3] = static_cast<std::uint8_t>(m.state);
  d[4] = static_cast<std::uint8_t>((static_cast<std::uint8_t>(m.module) & 0x0F) | ((m.faults & 0x0F) << 4));
  d[5] = m.confidence > kConfidenceFull ? kConfidenceFull : m.confidence;
  d[6] = m.object_class;
  d[7] = m.age_4ms;
  return finish(ids.id(Offset::status), d, counter, m.result_tag);
}

std::array<CanFrame, 4> encode_result(const MessageIds& ids, const ObjectResult& r, std::uint8_t tag,
                                   std::span<const std::uint8_t, 4> counters) noexcept {
  std::array<CanFrame, 4> out{};
  std::array<std::uint8_t, 8> d{};
  for (int k = 0; k < 3; ++k) {
    put_u16(d, 2 + 2 * k, static_cast<std::uint16_t>(scaled<std::int16_t>(r.position[k], 0.00025)));
  }
  out[0] = finish(ids.id(Offset::position), d, counters[0], tag);
  d = {};
  for (int k = 0; k < 3; ++k) {
    put_u16(d, 2 + 2 * k, static_cast<std::uint16_t>(scaled<std::int16_t>(r.rpy[k] / kDeg, 0.01)));
  }
  out[1] = finish(ids.id(Offset::orientation), d, counters[1], tag);
  d = {};
  for (int k = 0; k < 3; ++k) put_u16(d, 2 + 2 * k, scaled<std::uint16_t>(r.semi_axes[k], 0.0001));
  out[2] = finish(ids.id(Offset::size), d, counters[2], tag);
  d = {};
  d[2] = scaled<std::uint8_t>(r.e1, 0.01);
  d[3] = scaled<std::uint8_t>(r.e2, 0.01);
  d[4] = scaled<std::uint8_t>(r.fit_rms, 0.0001);
  d[5] = r.objects_seen;
  put_u16(d, 6, r.points_used);
  out[3] = finish(ids.id(Offset::shape), d, counters[3], tag);
  return out;
}

Result<Message> decode(const MessageIds& ids, const CanFrame& f) noexcept {
  if (f.id < ids.base || f.id >= ids.base + 16) return unexpected(Errc::not_found, "not a sqpose identifier");
  Message m;
  switch (static_cast<Offset>(f.id - ids.base)) {
    case Offset::request: m.kind = Kind::request; break;
    case Offset::alive: m.kind = Kind::alive; break;
    case Offset::status: m.kind = Kind::status; break;
    case Offset::position: m.kind = Kind::position; break;
    case Offset::orientation: m.kind = Kind::orientation; break;
    case Offset::size: m.kind = Kind::size; break;
    case Offset::shape: m.kind = Kind::shape; break;
    default: return unexpected(Errc::not_found, "unused identifier of the sqpose block");
  }
  if (f.dlc != kDlc) return unexpected(Errc::invalid_argument, "DLC must be 8");
  const auto& d = f.data;
  m.counter = d[1] & 0x0F;
  m.tag = static_cast<std::uint8_t>(d[1] >> 4);
  switch (m.kind) {
    case Kind::request:
      m.tag = 0;
      m.request.request_id = d[2];
      m.request.command = static_cast<Command>(d[3]);
      m.request.target_class = d[4];
      m.request.frame = static_cast<FrameSel>(d[5] & 0x01);
      m.request.select = static_cast<SelectMode>((d[5] >> 2) & 0x03);
      m.request.timeout_ms = get_u16(d, 6);
      break;
    case Kind::alive:
      m.tag = 0;
      m.alive.arm_state = static_cast<ArmState>(d[2]);
      m.alive.motion_enabled = (d[3] & 1) != 0;
      m.alive.camera_on_arm = (d[3] & 2) != 0;
      break;
    case Kind::status:
      m.status.result_tag = m.tag;
      m.status.request_id = d[2];
      m.status.state = static_cast<RequestState>(d[3]);
      m.status.module = static_cast<ModuleState>(d[4] & 0x0F);
      m.status.faults = static_cast<std::uint8_t>(d[4] >> 4);
      m.status.confidence = d[5];
      m.status.object_class = d[6];
      m.status.age_4ms = d[7];
      break;
    case Kind::position:
      for (int k = 0; k < 3; ++k) m.result.position[k] = get_i16(d, 2 + 2 * k) * 0.00025;
      break;
    case Kind::orientation:
      for (int k = 0; k < 3; ++k) m.result.rpy[k] = get_i16(d, 2 + 2 * k) * 0.01 * kDeg;
      break;
    case Kind::size:
      for (int k = 0; k < 3; ++k) m.result.semi_axes[k] = get_u16(d, 2 + 2 * k) * 0.0001;
      break;
    case Kind::shape:
      m.result.e1 = d[2] * 0.01;
      m.result.e2 = d[3] * 0.01;
      m.result.fit_rms = d[4] * 0.0001;
      m.result.objects_seen = d[5];
      m.result.points_used = get_u16(d, 6);
      break;
  }
  return m;
}

CounterCheck::Verdict CounterCheck::check(std::uint8_t counter) noexcept {
  counter &= 0x0F;
  last_lost_ = 0;
  if (!synced_) {
    synced_ = true;
    last_ = counter;
    return Verdict::accepted;
  }
  const auto delta = static_cast<std::uint8_t>((counter - last_) & 0x0F);
  if (delta == 0) return Verdict::duplicate;  // last_ unchanged
  last_ = counter;  // accepted or not, the next frame is judged against this one
  if (delta == 1) return Verdict::accepted;
  if (delta <= 3) {
    last_lost_ = static_cast<std::uint8_t>(delta - 1);
    return Verdict::accepted_with_loss;
  }
  return Verdict::sequence;
}

void Receiver::resync() noexcept {
  for (auto& c : counters_) c.reset();
}

Receiver::Outcome Receiver::accept(const CanFrame& f) noexcept {
  Outcome o;
  if (f.id < ids_.base || f.id >= ids_.base + 16) {
    ++stats_.foreign_id;
    o.reject = Reject::foreign_id;
    return o;
  }
  auto decoded = decode(ids_, f);
  if (!decoded) {
    if (decoded.error().code == Errc::not_found) {
      ++stats_.unexpected_id;
      o.reject = Reject::unexpected_id;
    } else {
      ++stats_.bad_dlc;
      o.reject = Reject::bad_dlc;
    }
    return o;
  }
  const Kind k = decoded->kind;
  const bool from_controller = k == Kind::request || k == Kind::alive;
  if (from_controller != (side_ == Side::module)) {
    ++stats_.unexpected_id;
    o.reject = Reject::unexpected_id;
    return o;
  }
  if (frame_crc(f.id, f.data) != f.data[0]) {
    ++stats_.bad_crc;
    o.reject = Reject::bad_crc;
    return o;
  }
  CounterCheck& cc = counters_[static_cast<std::size_t>(k)];
  switch (cc.check(decoded->counter)) {
    case CounterCheck::Verdict::accepted: break;
    case CounterCheck::Verdict::accepted_with_loss: stats_.lost += cc.last_lost(); break;
    case CounterCheck::Verdict::duplicate:
      ++stats_.duplicate;
      o.reject = Reject::duplicate;
      return o;
    case CounterCheck::Verdict::sequence:
      ++stats_.sequence;
      o.reject = Reject::sequence;
      return o;
  }
  ++stats_.accepted;
  o.message = *decoded;
  return o;
}

bool ResultAssembler::feed(const Message& msg, std::int64_t now_ns, CommittedResult& out) noexcept {
  switch (msg.kind) {
    case Kind::position:
      pending_.position = msg.result.position;
      break;
    case Kind::orientation:
      pending_.rpy = msg.result.rpy;
      break;
    case Kind::size:
      pending_.semi_axes = msg.result.semi_axes;
      break;
    case Kind::shape:
      pending_.e1 = msg.result.e1;
      pending_.e2 = msg.result.e2;
      pending_.fit_rms = msg.result.fit_rms;
      pending_.objects_seen = msg.result.objects_seen;
      pending_.points_used = msg.result.points_used;
      break;
    case Kind::status: {
      const std::uint8_t tag = msg.status.result_tag;
      if (tag == 0) return false;  // cyclic status: commits nothing
      constexpr std::int64_t kWindow = std::int64_t{kCommitWindowMs} * 1'000'000;
      bool complete = true;
      for (const Part& p : parts_) {
        complete = complete && p.present && p.tag == tag && now_ns - p.at_ns <= kWindow;
      }
      parts_ = {};
      if (!complete) {
        ++incomplete_;
        return false;
      }
      ++committed_;
      out.tag = tag;
      out.status = msg.status;
      out.result = pending_;
      out.commit_ns = now_ns;
      out.capture_ns = now_ns - std::int64_t{msg.status.age_4ms} * kResultAgeUnitNs;
      return true;
    }
    default: return false;
  }
  Part& p = parts_[part_index(msg.kind)];
  p.present = true;
  p.tag = msg.tag;
  p.at_ns = now_ns;
  return false;
}

}  // namespace sqpose::protocol
