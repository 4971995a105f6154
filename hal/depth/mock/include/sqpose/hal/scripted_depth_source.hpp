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
#include "sqpose/hal/playback_source.hpp"

namespace sqpose::hal {

class ScriptedDepthSource final : public PlaybackSource {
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
  /// \return the next frame; Errc::unavailable when stopped or after the last frame
  ///         (state() == ended) without loop; Errc::no_device while unplugged;
  ///         Errc::busy while every ring slot is held.
  Result<DepthFrame> next_frame(int timeout_ms) override;

 private:
  struct Scripted {
    std::vector<std::uint16_t> raw;
    std::uint32_t lost_packets;
  };
  MonoNs period_ns_;
  bool loop_;
  std::vector<Scripted> frames_;
  std::size_t next_ = 0;
  std::uint32_t drop_next_ = 0;
  bool plugged_ = true;
};

}  // namespace sqpose::hal
