// SPDX-License-Identifier: BSD-3-Clause
// A DepthSource for host tests and the simulated board: serves the raw frames given to it
// at set-up (e.g. rendered by tools/synth, or decoded from files by tools/io), in order,
// one per call, through the same fixed ring as the real sources. Timestamps and device
// ticks advance one frame period per frame on the given Clock (simulated time: it never
// sleeps). Scripts: per-frame packet loss, dropped frames, unplug and replug.
// Allocation: add_frame() copies; nothing after start().
#pragma once

#include <cstdint>
#include <vector>

#include "sqpose/hal/clock.hpp"
#include "sqpose/hal/depth_frame_ring.hpp"
#include "sqpose/hal/depth_source.hpp"

namespace sqpose::hal {

class ScriptedDepthSource final : public DepthSource {
 public:
  ScriptedDepthSource(const DepthCalibration& calibration, const Clock& clock,
                      MonoNs frame_period_ns = 33'366'667, bool loop = false);

  /// Appends a 640x480 raw frame. `lost_packets` is reported with it (the script decides
  /// what the pixels look like). \return Errc::invalid_argument for a wrong size.
  Status add_frame(std::span<const std::uint16_t> raw, std::uint32_t lost_packets = 0);
  /// The next `n` frames of the device never arrive (sequence gap, dropped_before).
  void drop_next(std::uint32_t n) noexcept { drop_next_ += n; }
  void unplug() noexcept { plugged_ = false; }
  void replug() noexcept { plugged_ = true; }

  Status start() override;
  void stop() noexcept override;
  /// \return the next frame; Errc::unavailable when stopped or after the last frame
  ///         (state() == ended) without loop; Errc::no_device while unplugged;
  ///         Errc::busy while every ring slot is held.
  Result<DepthFrame> next_frame(int timeout_ms) override;
  void release(const DepthFrame& frame) noexcept override { ring_.release(frame.slot); }
  const DepthCalibration& calibration() const noexcept override { return calibration_; }
  DepthStats stats() const noexcept override;
  SourceState state() const noexcept override { return state_; }

 private:
  struct Scripted {
    std::vector<std::uint16_t> raw;
    std::uint32_t lost_packets;
  };
  DepthCalibration calibration_;
  const Clock& clock_;
  MonoNs period_ns_;
  bool loop_;
  DepthFrameRing ring_;
  std::vector<Scripted> frames_;
  std::size_t next_ = 0;
  std::uint64_t sequence_ = 0;
  std::uint32_t drop_next_ = 0;
  MonoNs start_ns_ = 0;
  bool plugged_ = true;
  SourceState state_ = SourceState::stopped;
  DepthStats stats_{};
};

}  // namespace sqpose::hal
