// SPDX-License-Identifier: BSD-3-Clause
// A source of camera images (YUYV or GREY), as V4L2 delivers them: a view into one of a
// fixed set of driver buffers, held until released. Implementations: V4l2Camera
// (hal/camera/v4l2), ImageSequenceCamera (hal/camera/mock).
#pragma once

#include <cstddef>
#include <cstdint>
#include <span>

#include "sqpose/core/status.hpp"
#include "sqpose/hal/clock.hpp"
#include "sqpose/hal/depth_source.hpp"  // SourceState

namespace sqpose::hal {

enum class PixelFormat : std::uint8_t {
  yuyv,  ///< YUV 4:2:2 packed, 2 bytes per pixel (Y0 U Y1 V).
  grey,  ///< 8-bit luminance.
};
const char* to_string(PixelFormat f) noexcept;
constexpr std::uint32_t bytes_per_pixel(PixelFormat f) noexcept {
  return f == PixelFormat::yuyv ? 2u : 1u;
}

/// The format a camera actually delivers (read back from the driver, which may adjust).
struct ImageFormat {
  std::uint32_t width = 640;
  std::uint32_t height = 480;
  PixelFormat pixel_format = PixelFormat::yuyv;
  std::uint32_t bytes_per_line = 0;  ///< Row stride (>= width * bytes per pixel).
  std::uint32_t size_image = 0;      ///< Bytes of one full image.
};

struct CameraFrame {
  std::span<const std::byte> data;  ///< size_image bytes.
  ImageFormat format;
  std::uint64_t sequence = 0;        ///< Driver sequence, normalised to 0 at start.
  MonoNs timestamp_ns = 0;           ///< CLOCK_MONOTONIC.
  std::uint32_t dropped_before = 0;  ///< Frames lost since the previous delivered one.
  std::uint32_t slot = 0;            ///< Buffer index; pass the frame back to release().
};

struct CameraStats {
  std::uint64_t frames = 0;          ///< Frames delivered.
  std::uint64_t dropped = 0;         ///< Sequence gaps.
  std::uint64_t errored = 0;         ///< Buffers the driver flagged as errored (requeued).
  std::uint64_t short_buffers = 0;   ///< Buffers with fewer bytes than a full image (requeued).
  std::uint64_t timeouts = 0;        ///< next_frame() calls that timed out.
  std::uint64_t disconnects = 0;     ///< Unplugs seen.
  std::uint64_t reopens = 0;         ///< Successful reopens after an unplug.
};

class CameraSource {
 public:
  virtual ~CameraSource() = default;
  CameraSource() = default;
  CameraSource(const CameraSource&) = delete;
  CameraSource& operator=(const CameraSource&) = delete;

  /// Opens, negotiates the format and starts streaming.
  /// \return ok; Errc::not_found (no such node); Errc::unavailable (not a capture device or
  ///         the format is not offered); Errc::busy (too many frames still held from
  ///         before a stop or an unplug: release them first); Errc::io.
  virtual Status start() = 0;
  virtual void stop() noexcept = 0;

  /// The next good frame within timeout_ms. Errored and short buffers are requeued and
  /// counted, never returned.
  /// \return the frame; Errc::timeout; Errc::no_device after an unplug (the source keeps
  ///         trying to reopen with back-off on later calls); Errc::unavailable if stopped.
  virtual Result<CameraFrame> next_frame(int timeout_ms) = 0;
  /// Requeues the frame's buffer. The frame is given back even when the requeue fails.
  /// \return ok; Errc::invalid_argument for a frame that is not held; the requeue's error
  ///         (Errc::no_device after an unplug).
  virtual Status release(const CameraFrame& frame) = 0;

  virtual ImageFormat format() const noexcept = 0;
  virtual CameraStats stats() const noexcept = 0;
  virtual SourceState state() const noexcept = 0;
};

}  // namespace sqpose::hal
