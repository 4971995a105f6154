// SPDX-License-Identifier: BSD-3-Clause
// Reassembles Kinect v1 depth frames from isochronous packets (12-byte header + data;
// start/middle/end flags; 8-bit sequence) and says exactly what was lost.
//
// The rules, after libfreenect's stream_process() with its weaknesses fixed:
//  - Zero-length packets (idle microframes) are ignored; shorter than a header, bad magic
//    or another stream's flag: garbage, dropped.
//  - Until a start-of-frame packet arrives the stream is unsynchronised and drops packets.
//  - A forward sequence gap of 1..max_gap packets is loss: the index advances, the holes keep
//    the fill value (all ones: every pixel reads 2047 = invalid, never stale bytes from an
//    older frame) and are counted in the frame's lost_packets. A gap that runs past the end
//    of the frame completes it (with holes) and continues in the next.
//  - A packet behind the expected sequence (reordered or duplicated): if it belongs to a
//    hole of the current frame it is put back (recovered); otherwise it is a duplicate.
//  - A larger gap, or a flag that does not fit the position (e.g. start-of-frame in the
//    middle), abandons the frame (resync); a start-of-frame packet immediately starts anew.
//  - Data longer than the slot: garbage and a hole. Shorter: kept, the tail stays invalid,
//    counted in short_packets.
//  - End-of-frame completes the frame; its timestamp is the end packet's (or the first
//    received packet's if the end was lost).
// Allocation: none (the packed frame buffer is a member). Thread-safety: one thread.
#pragma once

#include <array>
#include <bitset>
#include <cstdint>
#include <span>

#include "sqpose/hal/kinect_protocol.hpp"

namespace sqpose::hal::kinect {

/// A completed frame, valid only during FrameSink::on_frame().
struct AssembledFrame {
  std::span<const std::uint8_t> packed;  ///< kDepthPackedBytes of 11-bit data.
  std::uint32_t timestamp = 0;           ///< Device ticks.
  std::uint32_t lost_packets = 0;
  std::uint32_t short_packets = 0;
  std::uint32_t received_packets = 0;
};

class FrameSink {
 public:
  virtual ~FrameSink() = default;
  virtual void on_frame(const AssembledFrame& frame) noexcept = 0;
};

struct ReassemblerStats {
  std::uint64_t packets = 0;       ///< Packets placed into a frame.
  std::uint64_t ignored_empty = 0; ///< Zero-length packets.
  std::uint64_t garbage = 0;       ///< Too short, bad magic, wrong stream, too long.
  std::uint64_t unsynced = 0;      ///< Dropped while waiting for a start of frame.
  std::uint64_t lost = 0;          ///< Holes (net of recovered packets).
  std::uint64_t short_packets = 0;
  std::uint64_t duplicates = 0;
  std::uint64_t recovered = 0;
  std::uint64_t resyncs = 0;
  std::uint64_t frames = 0;
  std::uint64_t frames_incomplete = 0;
};

class DepthReassembler {
 public:
  /// libfreenect resynchronises on gaps above 5 packets; so do we.
  static constexpr std::uint8_t kMaxGap = 5;
  static constexpr std::uint8_t kFill = 0xFF;

  explicit DepthReassembler(FrameSink& sink) noexcept : sink_(sink) {}
  DepthReassembler(const DepthReassembler&) = delete;
  DepthReassembler& operator=(const DepthReassembler&) = delete;

  /// Feeds one iso packet (header + data). May call sink.on_frame() once.
  void push(std::span<const std::uint8_t> packet) noexcept;
  /// Back to unsynchronised; a frame in progress is abandoned (not counted as a resync).
  void reset() noexcept;
  const ReassemblerStats& stats() const noexcept { return stats_; }

 private:
  static constexpr std::uint32_t kPackets = kDepthPacketsPerFrame;
  static std::size_t slot_bytes(std::uint32_t index) noexcept {
    return index + 1 == kPackets ? kDepthLastPayloadBytes : kDepthPayloadBytes;
  }
  static std::uint8_t expected_kind(std::uint32_t index) noexcept {
    return index == 0 ? kStartOfFrame : index + 1 == kPackets ? kEndOfFrame : kMiddleOfFrame;
  }
  void begin_frame(std::uint32_t timestamp) noexcept;
  void place(std::uint32_t index, std::span<const std::uint8_t> data) noexcept;
  void emit() noexcept;
  void resync(std::uint8_t kind, std::uint8_t seq, std::uint32_t timestamp,
              std::span<const std::uint8_t> data) noexcept;
  void start_with_sof(std::uint8_t seq, std::uint32_t timestamp,
                      std::span<const std::uint8_t> data) noexcept;

  FrameSink& sink_;
  bool synced_ = false;
  bool in_frame_ = false;      // the buffer holds a frame in progress
  std::uint32_t next_index_ = 0;
  std::uint8_t expected_seq_ = 0;
  std::uint32_t timestamp_ = 0;
  std::uint32_t lost_ = 0, short_ = 0, received_ = 0;
  std::bitset<kPackets> got_;
  std::array<std::uint8_t, kDepthPackedBytes> buffer_{};
  ReassemblerStats stats_;
};

}  // namespace sqpose::hal::kinect
