// SPDX-License-Identifier: BSD-3-Clause
// The shared part of the depth sources that play frames on the caller's own thread (the
// scripted mock, the fakenect replay, tools/replay's depth files): the fixed ring, the
// calibration, the state and counters, pacing on a Clock, and the delivery of a filled
// slot with its sequence number and the frames dropped before it. A subclass decides what
// comes next and fills the slot: start() calls begin(), next_frame() acquires a slot from
// ring_, fills it and hands it to deliver().
// Allocation: the ring, at construction; none after. Thread-safety: one thread.
#pragma once

#include <cstdint>

#include "sqpose/hal/clock.hpp"
#include "sqpose/hal/depth_frame_ring.hpp"
#include "sqpose/hal/depth_source.hpp"

namespace sqpose::hal {

class PlaybackSource : public DepthSource {
 public:
  /// Empties the ring (held frames stay valid until released); state stopped.
  void stop() noexcept override;
  void release(const DepthFrame& frame) noexcept final { ring_.release(frame.slot); }
  const DepthCalibration& calibration() const noexcept final { return calibration_; }
  DepthStats stats() const noexcept final;
  SourceState state() const noexcept final { return state_; }

 protected:
  static constexpr const char* kEverySlotHeld = "every frame slot is held; release frames";

  PlaybackSource(const DepthCalibration& calibration, const Clock& clock);

  /// Playback from the top: the ring emptied, sequence 0, nothing dropped pending, the
  /// start time now, streaming.
  void begin() noexcept;
  /// \return ok while playing (streaming or disconnected), else Errc::unavailable with
  ///         `ended` (state ended) or `stopped`.
  Status check_playing(const char* ended, const char* stopped) const noexcept;
  /// The end of a finite playback: state ended. \return Errc::unavailable with `why`.
  Unexpected<Error> end(const char* why) noexcept;
  /// Waits on the clock until `due` if that is at most timeout_ms away.
  /// \return ok; else, having waited timeout_ms, Errc::timeout with `not_due`.
  Status wait_until(MonoNs due, int timeout_ms, const char* not_due) const noexcept;
  /// `n` frames of the device never come: their sequence numbers are used up and the
  /// next delivered frame's dropped_before counts them.
  void skip(std::uint32_t n) noexcept;
  /// skip(n), and counted in stats().frames_dropped.
  void drop(std::uint32_t n) noexcept;
  /// The sequence number the next delivered frame gets.
  std::uint64_t sequence() const noexcept { return sequence_; }
  /// Publishes the filled `slot` with `meta`'s times, ticks and packet counts; sets its
  /// sequence and dropped_before, counts it. \return the frame, now held.
  Result<DepthFrame> deliver(int slot, DepthFrame meta) noexcept;

  const Clock& clock_;
  DepthFrameRing ring_;
  DepthCalibration calibration_;
  SourceState state_ = SourceState::stopped;
  DepthStats stats_{};
  MonoNs start_ns_ = 0;  ///< When begin() was called (a subclass may move it, e.g. on a loop).

 private:
  std::uint64_t sequence_ = 0;
  std::uint32_t pending_dropped_ = 0;
};

}  // namespace sqpose::hal
