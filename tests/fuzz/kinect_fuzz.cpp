// SPDX-License-Identifier: BSD-3-Clause
// The Kinect v1 depth packet reassembler and the GM/RB reply and calibration parsers
// (hal/depth/kinect). Byte 0 picks the mode:
//  - even: arbitrary packets. Then [length u16 mod 1921][bytes] repeated; before them a
//    control reply is checked (parse_reply, parse_zero_plane, device_calibration).
//    Invariants: a frame is exactly kDepthPackedBytes; lost + received <= packets per
//    frame; short <= received; the stats stay consistent (no counter wraps below zero);
//    a device table holds NaN or metres in (0, 10], never garbage.
//  - odd: a real stream (frames whose bytes identify the frame and never equal the fill
//    byte) passed through a scripted bad link: packets dropped, duplicated, delayed by up
//    to 7 packets, truncated, lengthened, header-corrupted, interleaved with garbage.
//    Invariant: every byte of an emitted frame is either the fill (a hole: invalid depth)
//    or that byte of one single sent frame: no stale bytes, no mixture of frames, and a
//    frame reported complete is exactly a frame that was sent.
#include <algorithm>
#include <cmath>
#include <cstdint>
#include <cstring>
#include <deque>
#include <vector>

#include "fuzz_check.hpp"
#include "sqpose/hal/depth_convert.hpp"
#include "sqpose/hal/kinect_protocol.hpp"
#include "sqpose/hal/kinect_reassembler.hpp"

namespace {

using namespace sqpose;
using namespace sqpose::hal::kinect;

constexpr std::uint8_t kPatternMod = 251;  // pattern bytes are 0..250: never the fill 0xFF

constexpr std::uint32_t kMaxFrames = 3;

// The bytes of sent frame k (computed once: the checks compare every byte).
const std::uint8_t* frame_bytes(std::uint32_t k) {
  static const std::vector<std::uint8_t> table = [] {
    std::vector<std::uint8_t> t(kMaxFrames * kDepthPackedBytes);
    for (std::uint32_t f = 0; f < kMaxFrames; ++f) {
      for (std::size_t i = 0; i < kDepthPackedBytes; ++i) {
        t[f * kDepthPackedBytes + i] = static_cast<std::uint8_t>((f * 131u + i * 7u + i / 1748u) % kPatternMod);
      }
    }
    return t;
  }();
  return table.data() + std::size_t{k} * kDepthPackedBytes;
}

std::uint8_t pattern(std::uint32_t frame, std::size_t offset) { return frame_bytes(frame)[offset]; }

struct CheckingSink final : FrameSink {
  std::uint32_t frames_sent = 0;  // frames 0..frames_sent-1 exist (odd mode)
  bool structured = false;
  std::uint64_t frames = 0;
  void on_frame(const AssembledFrame& f) noexcept override {
    ++frames;
    FUZZ_CHECK(f.packed.size() == kDepthPackedBytes);
    FUZZ_CHECK(f.lost_packets + f.received_packets <= kDepthPacketsPerFrame);
    FUZZ_CHECK(f.short_packets <= f.received_packets);
    if (!structured) return;
    // Which sent frame is this? The first byte that is not fill decides.
    std::size_t first = 0;
    while (first < f.packed.size() && f.packed[first] == DepthReassembler::kFill) ++first;
    if (first == f.packed.size()) {
      FUZZ_CHECK(f.received_packets == 0 || f.short_packets > 0);
      return;
    }
    std::uint32_t k = 0;
    while (k < frames_sent && pattern(k, first) != f.packed[first]) ++k;
    FUZZ_CHECK(k < frames_sent);
    std::size_t filled = 0;
    const std::uint8_t* want = frame_bytes(k);
    for (std::size_t i = first; i < f.packed.size(); ++i) {
      const std::uint8_t b = f.packed[i];
      if (b == DepthReassembler::kFill) continue;
      ++filled;
      FUZZ_CHECK(b == want[i]);
    }
    if (f.lost_packets == 0 && f.short_packets == 0) {
      FUZZ_CHECK(first == 0 && filled == f.packed.size());
    }
  }
};

void check_stats(const ReassemblerStats& s) {
  constexpr std::uint64_t kHuge = std::uint64_t{1} << 62;  // a wrapped "negative" count
  FUZZ_CHECK(s.lost < kHuge && s.packets < kHuge && s.frames_incomplete <= s.frames);
}

void control_replies(FuzzInput& in) {
  const unsigned char* p = nullptr;
  const std::size_t n = in.take(in.byte() * 2u, p);
  const std::span<const std::uint8_t> reply(p, n);
  const std::uint16_t tag = static_cast<std::uint16_t>(in.u16());
  auto r = parse_reply(reply, Opcode::fixed_params, tag);
  if (!r) return;
  FUZZ_CHECK(r->size() + kCmdHeaderBytes == reply.size());
  auto z = parse_zero_plane(*r);
  if (!z) return;
  z->const_shift = static_cast<std::uint16_t>(in.u16());
  auto cal = device_calibration(*z);
  if (!cal) return;
  FUZZ_CHECK(std::isfinite(cal->intrinsics.fx) && cal->intrinsics.fx > 0);
  for (std::size_t raw = 0; raw < hal::kRawDepthValues; ++raw) {
    const float m = cal->metres[raw];
    FUZZ_CHECK(std::isnan(m) || (m > 0 && m <= kMaxDepthMetres));
  }
  FUZZ_CHECK(std::isnan(cal->metres[hal::kRawDepthInvalid]));
}

void raw_packets(FuzzInput& in) {
  control_replies(in);
  CheckingSink sink;
  DepthReassembler r(sink);
  while (in.remaining() > 0) {
    const std::size_t len = in.u16() % (kPacketHeaderBytes + kDepthPayloadBytes + 161);
    const unsigned char* p = nullptr;
    const std::size_t n = in.take(len, p);
    r.push({p, n});
    check_stats(r.stats());
  }
  FUZZ_CHECK(sink.frames == r.stats().frames);
}

struct Packet {
  std::vector<std::uint8_t> bytes;
};

Packet make_packet(std::uint32_t frame, std::uint32_t index, std::uint8_t seq) {
  const std::size_t len = index + 1 == kDepthPacketsPerFrame ? kDepthLastPayloadBytes : kDepthPayloadBytes;
  Packet p;
  p.bytes.resize(kPacketHeaderBytes + len);
  PacketHeader h;
  h.flag = static_cast<std::uint8_t>(kStreamDepth + (index == 0 ? kStartOfFrame
                                                     : index + 1 == kDepthPacketsPerFrame ? kEndOfFrame
                                                                                          : kMiddleOfFrame));
  h.sequence = seq;
  h.timestamp = frame * kDepthFramePeriodTicks;
  write_packet_header(h, p.bytes);
  std::memcpy(p.bytes.data() + kPacketHeaderBytes, frame_bytes(frame) + std::size_t{index} * kDepthPayloadBytes, len);
  return p;
}

void structured_stream(FuzzInput& in) {
  CheckingSink sink;
  sink.structured = true;
  DepthReassembler r(sink);
  const std::uint32_t frames = 1 + in.byte() % kMaxFrames;
  sink.frames_sent = frames;
  std::uint8_t seq = in.byte();
  std::deque<Packet> delayed;  // packets held back, each released after a few others
  std::deque<int> delay_left;
  Packet previous;
  auto deliver = [&](const Packet& p) {
    r.push(p.bytes);
    check_stats(r.stats());
  };
  for (std::uint32_t f = 0; f < frames; ++f) {
    for (std::uint32_t i = 0; i < kDepthPacketsPerFrame; ++i) {
      Packet p = make_packet(f, i, seq++);
      // Most packets pass untouched: one script byte per 8 packets (ops on a packet
      // when its bit says so), so a short input still describes a long stream.
      const std::uint8_t op = in.remaining() > 0 && (i % 8 == 0 || in.data()[0] & 1) ? in.byte() : 0;
      switch (op % 16) {
        case 1: continue;  // lost
        case 2: deliver(p); deliver(p); break;  // duplicated
        case 3:  // delayed by 1..7 packets (iso USB does not reorder further)
          delayed.push_back(p);
          delay_left.push_back(1 + (op >> 4) % 7);
          break;
        case 4: p.bytes.resize(kPacketHeaderBytes + (op >> 4) * 100u); deliver(p); break;  // short
        case 5: p.bytes.resize(p.bytes.size() + 1 + (op >> 4)); deliver(p); break;  // too long
        case 6: p.bytes[0] = 'X'; deliver(p); break;  // bad magic
        case 7: p.bytes[3] = static_cast<std::uint8_t>(op); deliver(p); break;  // wrong flag
        case 8: deliver(Packet{{}}); deliver(p); break;  // idle microframe
        case 9: {  // garbage of the input's choosing, then the packet
          const unsigned char* g = nullptr;
          const std::size_t n = in.take(op >> 4, g);
          r.push({g, n});
          deliver(p);
          break;
        }
        case 10: if (!previous.bytes.empty()) deliver(previous); deliver(p); break;  // stale repeat
        default: deliver(p); break;
      }
      previous = p;
      for (std::size_t d = 0; d < delayed.size();) {
        if (--delay_left[d] == 0) {
          deliver(delayed[d]);
          delayed.erase(delayed.begin() + static_cast<std::ptrdiff_t>(d));
          delay_left.erase(delay_left.begin() + static_cast<std::ptrdiff_t>(d));
        } else {
          ++d;
        }
      }
    }
  }
  for (const Packet& p : delayed) deliver(p);
  FUZZ_CHECK(sink.frames == r.stats().frames);
  FUZZ_CHECK(sink.frames <= frames + 1);
}

}  // namespace

extern "C" int LLVMFuzzerTestOneInput(const std::uint8_t* data, std::size_t size) {
  FuzzInput in(data, size);
  if (in.byte() & 1) {
    structured_stream(in);
  } else {
    raw_packets(in);
  }
  return 0;
}
