// SPDX-License-Identifier: BSD-3-Clause
// The CAN protocol codec (core/protocol): decode, both receivers' checks and the
// controller's result assembly over a stream of arbitrary frames, plus encode/decode round
// trips of values built from the input.
// Input: byte 0 picks the base id; then frames of 12 bytes (id low, id high, dlc, data[8],
// milliseconds since the previous frame); the values for the round trips are read from the
// same bytes.
// Invariants:
//  - decode() of any frame either fails (foreign id, unused id, DLC != 8) or re-encodes to
//    the same payload bytes (a decoder that loses or invents bits would not);
//  - every frame lands in exactly one receiver counter; an accepted frame has DLC 8, an id
//    of the block and a correct CRC;
//  - a committed result is made of the last accepted data frames of its tag, all received
//    within the commit window, and every value in it is finite;
//  - encode/decode of requests, alive, status and results: fields in range come back equal
//    (results within half a wire unit), non-finite values come back as 0, never NaN.
#include <array>
#include <cmath>
#include <cstdint>
#include <cstring>
#include <optional>

#include "fuzz_check.hpp"
#include "sqpose/core/protocol/arm_protocol.hpp"

namespace {

using namespace sqpose;
using namespace sqpose::protocol;

bool used_id(const MessageIds& ids, std::uint16_t id) {
  if (id < ids.base || id >= ids.base + 16) return false;
  const int o = id - ids.base;
  return o <= 1 || (o >= 8 && o <= 12);
}

bool finite(const ObjectResult& r) {
  return r.position.allFinite() && r.rpy.allFinite() && r.semi_axes.allFinite() &&
         std::isfinite(r.e1) && std::isfinite(r.e2) && std::isfinite(r.fit_rms);
}

// Re-encodes a decoded message; bytes 2..7 must be what the frame carried (masked to the
// bits the protocol defines).
void check_reencode(const MessageIds& ids, const CanFrame& f, const Message& m) {
  std::array<std::uint8_t, 8> want = f.data;
  CanFrame g;
  switch (m.kind) {
    case Kind::request:
      g = encode(ids, m.request, m.counter);
      want[5] &= 0x0D;  // bit 0 frame, bits 2..3 select; the rest is reserved
      break;
    case Kind::alive:
      g = encode(ids, m.alive, m.counter);
      want[3] &= 0x03;
      want[4] = want[5] = want[6] = want[7] = 0;
      break;
    case Kind::status:
      g = encode(ids, m.status, m.counter);
      if (want[5] > 200) want[5] = 200;  // confidence saturates at 100 %
      break;
    default: {
      const std::array<std::uint8_t, 4> counters{m.counter, m.counter, m.counter, m.counter};
      ObjectResult r = m.result;
      const auto frames = encode_result(ids, r, m.tag, counters);
      g = frames[static_cast<std::size_t>(m.kind) - static_cast<std::size_t>(Kind::position)];
      break;  // data frames: every bit of bytes 2..7 is a value
    }
  }
  FUZZ_CHECK(g.id == f.id && g.dlc == kDlc);
  for (int i = 2; i < 8; ++i) FUZZ_CHECK(g.data[static_cast<std::size_t>(i)] == want[static_cast<std::size_t>(i)]);
  FUZZ_CHECK((g.data[1] & 0x0F) == m.counter);
  FUZZ_CHECK(g.data[0] == frame_crc(g.id, g.data));
}

double any_double(FuzzInput& in) {
  std::uint64_t bits = std::uint64_t{in.u32()} | (std::uint64_t{in.u32()} << 32);
  double d;
  std::memcpy(&d, &bits, sizeof d);
  return d;
}

// |decoded - clamp(v)| <= unit / 2 (+ rounding), or decoded == 0 for non-finite v.
void check_scaled(double v, double decoded, double unit, double lo, double hi) {
  FUZZ_CHECK(std::isfinite(decoded));
  if (!std::isfinite(v)) {
    FUZZ_CHECK(decoded == 0.0);
    return;
  }
  const double c = v < lo ? lo : v > hi ? hi : v;
  FUZZ_CHECK(std::abs(decoded - c) <= unit * 0.5000001 + 1e-12);
}

void round_trips(const MessageIds& ids, FuzzInput& in) {
  PoseRequest q;
  q.request_id = in.byte();
  q.command = static_cast<Command>(in.byte() % 6);
  q.target_class = in.byte();
  q.frame = static_cast<FrameSel>(in.byte() & 1);
  q.select = static_cast<SelectMode>(in.byte() % 3);
  q.timeout_ms = static_cast<std::uint16_t>(in.u16());
  const std::uint8_t counter = in.byte() & 0x0F;
  auto dq = decode(ids, encode(ids, q, counter));
  FUZZ_CHECK(dq.has_value() && dq->kind == Kind::request && dq->counter == counter);
  FUZZ_CHECK(dq->request.request_id == q.request_id && dq->request.command == q.command &&
             dq->request.target_class == q.target_class && dq->request.frame == q.frame &&
             dq->request.select == q.select && dq->request.timeout_ms == q.timeout_ms);

  StatusMsg s;
  s.result_tag = in.byte() & 0x0F;
  s.request_id = in.byte();
  s.state = static_cast<RequestState>(in.byte() % 11);
  s.module = static_cast<ModuleState>(in.byte() % 4);
  s.faults = in.byte() & 0x0F;
  s.confidence = in.byte();
  s.object_class = in.byte();
  s.age_4ms = in.byte();
  auto ds = decode(ids, encode(ids, s, counter));
  FUZZ_CHECK(ds.has_value() && ds->kind == Kind::status);
  FUZZ_CHECK(ds->status.result_tag == s.result_tag && ds->status.request_id == s.request_id &&
             ds->status.state == s.state && ds->status.module == s.module &&
             ds->status.faults == s.faults && ds->status.object_class == s.object_class &&
             ds->status.age_4ms == s.age_4ms &&
             ds->status.confidence == (s.confidence > 200 ? 200 : s.confidence));

  ObjectResult r;
  for (int k = 0; k < 3; ++k) r.position[k] = any_double(in);
  for (int k = 0; k < 3; ++k) r.rpy[k] = any_double(in);
  for (int k = 0; k < 3; ++k) r.semi_axes[k] = any_double(in);
  r.e1 = any_double(in);
  r.e2 = any_double(in);
  r.fit_rms = any_double(in);
  r.objects_seen = in.byte();
  r.points_used = static_cast<std::uint16_t>(in.u16());
  const std::uint8_t tag = in.byte() & 0x0F;
  const std::array<std::uint8_t, 4> counters{counter, counter, counter, counter};
  const auto frames = encode_result(ids, r, tag, counters);
  ObjectResult got;
  for (const CanFrame& f : frames) {
    auto m = decode(ids, f);
    FUZZ_CHECK(m.has_value() && m->tag == tag && m->counter == counter);
    switch (m->kind) {
      case Kind::position: got.position = m->result.position; break;
      case Kind::orientation: got.rpy = m->result.rpy; break;
      case Kind::size: got.semi_axes = m->result.semi_axes; break;
      case Kind::shape:
        got.e1 = m->result.e1, got.e2 = m->result.e2, got.fit_rms = m->result.fit_rms;
        got.objects_seen = m->result.objects_seen, got.points_used = m->result.points_used;
        break;
      default: FUZZ_CHECK(false);
    }
  }
  constexpr double kDeg = 3.14159265358979323846 / 180.0;
  for (int k = 0; k < 3; ++k) {
    check_scaled(r.position[k], got.position[k], 0.00025, -32768 * 0.00025, 32767 * 0.00025);
    check_scaled(r.semi_axes[k], got.semi_axes[k], 0.0001, 0, 65535 * 0.0001);
    // Orientation is scaled in degrees: compare in degrees.
    const double deg = r.rpy[k] / kDeg;
    check_scaled(std::isfinite(deg) ? deg : r.rpy[k], got.rpy[k] / kDeg, 0.01, -327.68, 327.67);
  }
  check_scaled(r.e1, got.e1, 0.01, 0, 2.55);
  check_scaled(r.e2, got.e2, 0.01, 0, 2.55);
  check_scaled(r.fit_rms, got.fit_rms, 0.0001, 0, 0.0255);
  FUZZ_CHECK(got.objects_seen == r.objects_seen && got.points_used == r.points_used);

  // Orientation: rpy -> matrix -> rpy -> matrix is the same rotation (for finite angles).
  if (r.rpy.allFinite() && r.rpy.cwiseAbs().maxCoeff() < 1e6) {
    const Mat3d R = matrix_from_rpy(r.rpy);
    const Vec3d back = rpy_from_matrix(R);
    FUZZ_CHECK(back.allFinite());
    FUZZ_CHECK((matrix_from_rpy(back) - R).cwiseAbs().maxCoeff() < 1e-6);
  }
}

}  // namespace

extern "C" int LLVMFuzzerTestOneInput(const std::uint8_t* data, std::size_t size) {
  FuzzInput in(data, size);
  MessageIds ids;
  ids.base = static_cast<std::uint16_t>(0x010 + 0x10 * (in.byte() % 0x7F));
  FUZZ_CHECK(ids.validate().ok());

  Receiver module_rx(ids, Receiver::Side::module), controller_rx(ids, Receiver::Side::controller);
  ResultAssembler assembler;
  // What the assembler was given last per data frame (to check a commit against).
  struct Last {
    bool present = false;
    std::uint8_t tag = 0;
    std::int64_t at_ns = 0;
    Message m;
  };
  std::array<Last, 4> last{};
  std::int64_t now_ns = 0;
  std::uint64_t fed = 0;

  while (in.remaining() >= 12) {
    CanFrame f;
    f.id = static_cast<std::uint16_t>((in.byte() | (in.byte() << 8)) & 0x7FF);
    // Most frames are close to the block, so the interesting paths are reached.
    if ((f.id & 0x400) == 0) f.id = static_cast<std::uint16_t>(ids.base + (f.id & 0x0F));
    f.dlc = in.byte();
    if (f.dlc < 0x80) f.dlc = kDlc;
    for (auto& b : f.data) b = in.byte();
    const std::uint8_t gap_ms = in.byte();
    now_ns += std::int64_t{gap_ms % 64} * 1'000'000;
    // Half of the frames get a correct CRC (a corrupted CRC is just one more reject).
    if (gap_ms & 0x80) f.data[0] = frame_crc(f.id, f.data);

    auto m = decode(ids, f);
    if (m) check_reencode(ids, f, *m);
    else FUZZ_CHECK(!used_id(ids, f.id) || f.dlc != kDlc);

    ++fed;
    for (Receiver* rx : {&module_rx, &controller_rx}) {
      const Receiver::Outcome o = rx->accept(f);
      FUZZ_CHECK(rx->stats().accepted + rx->stats().rejected() == fed);
      if (!o.ok()) continue;
      FUZZ_CHECK(f.dlc == kDlc && f.id >= ids.base && f.id < ids.base + 16);
      FUZZ_CHECK(frame_crc(f.id, f.data) == f.data[0]);
      if (rx != &controller_rx) continue;
      const Message& msg = o.message;
      if (msg.kind >= Kind::position) {
        Last& l = last[static_cast<std::size_t>(msg.kind) - static_cast<std::size_t>(Kind::position)];
        l = Last{true, msg.tag, now_ns, msg};
      }
      CommittedResult out;
      const bool committed = assembler.feed(msg, now_ns, out);
      const bool commit_frame = msg.kind == Kind::status && msg.status.result_tag != 0;
      FUZZ_CHECK(commit_frame || !committed);
      if (!commit_frame) continue;
      bool complete = true;  // what the protocol promises is delivered
      for (const Last& l : last) {
        complete = complete && l.present && l.tag == msg.status.result_tag &&
                   now_ns - l.at_ns <= std::int64_t{kCommitWindowMs} * 1'000'000;
      }
      FUZZ_CHECK(committed == complete);
      if (!committed) {
        last = {};
        continue;
      }
      FUZZ_CHECK(out.tag == msg.status.result_tag && out.commit_ns == now_ns);
      for (const Last& l : last) {
        FUZZ_CHECK(l.present && l.tag == out.tag);
        FUZZ_CHECK(now_ns - l.at_ns <= std::int64_t{kCommitWindowMs} * 1'000'000);
      }
      FUZZ_CHECK(out.result.position == last[0].m.result.position);
      FUZZ_CHECK(out.result.rpy == last[1].m.result.rpy);
      FUZZ_CHECK(out.result.semi_axes == last[2].m.result.semi_axes);
      FUZZ_CHECK(out.result.e1 == last[3].m.result.e1 && out.result.points_used == last[3].m.result.points_used);
      FUZZ_CHECK(finite(out.result));
      FUZZ_CHECK(out.capture_ns <= out.commit_ns);
      last = {};
    }
  }
  round_trips(ids, in);
  return 0;
}
