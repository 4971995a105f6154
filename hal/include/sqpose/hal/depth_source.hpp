// SPDX-License-Identifier: BSD-3-Clause
// A source of depth frames: raw 11-bit disparity images (Kinect v1 style) with the
// calibration that turns them into metres, timestamps, and honest loss counts. Frames are
// views into a fixed ring of buffers owned by the source; a frame stays valid until it is
// released. Implementations: KinectDepthSource (hal/depth/kinect, libusb),
// FakenectReplaySource (hal/depth/replay), replay::DepthFileReplaySource (tools/replay),
// ScriptedDepthSource (hal/depth/mock).
#pragma once

#include <array>
#include <cstdint>
#include <span>

#include "sqpose/core/status.hpp"
#include "sqpose/core/sensor/kinect_depth.hpp"
#include "sqpose/hal/clock.hpp"

namespace sqpose::hal {

/// The raw value of a pixel with no measurement (the sensor's own marker, and what the
/// HAL writes into every pixel a lost or short packet should have carried).
inline constexpr std::uint16_t kRawDepthInvalid = ::sqpose::kinect::kRawDepthInvalid;
inline constexpr std::size_t kRawDepthValues = ::sqpose::kinect::kRawDepthValues;

/// Pinhole intrinsics of the depth image, pixels. X = (u - cx) Z / fx, Y = (v - cy) Z / fy.
struct DepthIntrinsics {
  float fx = 0, fy = 0, cx = 0, cy = 0;
};

/// Raw value -> metres for every raw value (NaN = no depth), and the intrinsics.
struct DepthCalibration {
  enum class Origin : std::uint8_t {
    fallback,  ///< Published fits, not this unit (see hal/depth/kinect/depth_convert.hpp).
    device,    ///< Computed from the constants read from this unit.
  };
  DepthIntrinsics intrinsics;
  std::array<float, kRawDepthValues> metres{};
  Origin origin = Origin::fallback;
  const char* description = "";  ///< Static text saying where the numbers come from.

  float to_metres(std::uint16_t raw) const noexcept {
    return metres[raw & (kRawDepthValues - 1)];
  }
};

/// One delivered frame: a view into a ring slot.
struct DepthFrame {
  std::span<const std::uint16_t> raw;  ///< width*height raw values, row-major.
  std::uint32_t width = 0;
  std::uint32_t height = 0;
  std::uint64_t sequence = 0;       ///< Frame number since start; gaps are dropped frames.
  MonoNs host_ns = 0;               ///< CLOCK_MONOTONIC when the frame's last data arrived.
  std::uint64_t device_ticks = 0;   ///< The device's clock, unwrapped (Kinect: 60 MHz).
  std::uint32_t lost_packets = 0;   ///< Transport packets missing; their pixels are invalid.
  std::uint32_t short_packets = 0;  ///< Packets shorter than they should be (tail invalid).
  std::uint32_t dropped_before = 0; ///< Whole frames lost since the previous delivered one.
  std::uint8_t slot = 0;            ///< Ring slot; pass the frame back to release().

  bool complete() const noexcept { return lost_packets == 0 && short_packets == 0; }
};

struct DepthStats {
  std::uint64_t frames = 0;              ///< Frames delivered.
  std::uint64_t frames_incomplete = 0;   ///< Delivered with lost or short packets.
  std::uint64_t frames_dropped = 0;      ///< Lost before delivery (device gaps).
  std::uint64_t frames_overwritten = 0;  ///< Ready frames replaced because no one took them.
  std::uint64_t packets = 0;             ///< Transport packets accepted.
  std::uint64_t packets_lost = 0;        ///< Sequence gaps inside frames.
  std::uint64_t packets_garbage = 0;     ///< Too short, bad magic, wrong stream, too long.
  std::uint64_t packets_duplicate = 0;   ///< Repeats and stale out-of-order packets.
  std::uint64_t packets_recovered = 0;   ///< Late packets put back into their hole.
  std::uint64_t resyncs = 0;             ///< Frames abandoned to resynchronise.
  std::uint64_t disconnects = 0;         ///< Times the device went away.
  std::uint64_t command_retries = 0;     ///< Control commands sent again after a timeout.
};

enum class SourceState : std::uint8_t {
  stopped,       ///< Not started (or stopped).
  streaming,     ///< Frames are flowing.
  disconnected,  ///< The device went away; the source tries to reopen it.
  ended,         ///< A finite source (a recording without loop) has no more frames.
};

class DepthSource {
 public:
  virtual ~DepthSource() = default;
  DepthSource() = default;
  DepthSource(const DepthSource&) = delete;
  DepthSource& operator=(const DepthSource&) = delete;

  /// Starts streaming. \return ok, or the reason (Errc::no_device, Errc::io, ...).
  virtual Status start() = 0;
  /// Stops streaming. Frames still held stay valid until released. Safe to call twice.
  virtual void stop() noexcept = 0;

  /// The next frame, waiting at most timeout_ms. The frame holds its ring slot until
  /// release(); while every slot is held nothing is overwritten: new frames are dropped
  /// (and counted) and this returns an error (Errc::timeout or Errc::busy).
  /// \return the frame; Errc::timeout; Errc::no_device while disconnected;
  ///         Errc::unavailable if not started or if the source has ended.
  virtual Result<DepthFrame> next_frame(int timeout_ms) = 0;
  /// Gives the frame's slot back. Releasing a frame twice is harmless.
  virtual void release(const DepthFrame& frame) noexcept = 0;

  virtual const DepthCalibration& calibration() const noexcept = 0;
  virtual DepthStats stats() const noexcept = 0;
  virtual SourceState state() const noexcept = 0;
};

}  // namespace sqpose::hal
