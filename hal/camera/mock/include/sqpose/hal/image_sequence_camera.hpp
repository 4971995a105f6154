// SPDX-License-Identifier: BSD-3-Clause
// A CameraSource that serves images given to it at set-up, in order, one per call, with
// timestamps one frame period apart on the given Clock (simulated time: it never sleeps),
// counted from start(). Paced (optional): an image is delivered only once the clock has
// reached its timestamp, like a sensor at its frame rate (a late consumer gets the due
// images in order; this mock does not model a driver dropping frames for want of buffers).
// Scripts: lost images (their sequence numbers are skipped), unplug and replug. Like a driver it has
// capacity::kCameraBuffers buffers: while all are held, next_frame() says Errc::busy.
// Allocation: add_image() copies; nothing after.
#pragma once

#include <array>
#include <cstddef>
#include <vector>

#include "sqpose/hal/camera_source.hpp"
#include "sqpose/hal/capacity.hpp"
#include "sqpose/hal/clock.hpp"

namespace sqpose::hal {

class ImageSequenceCamera final : public CameraSource {
 public:
  ImageSequenceCamera(ImageFormat format, const Clock& clock, MonoNs frame_period_ns,
                      bool loop = false, bool paced = false);

  /// Appends an image (exactly format.size_image bytes); a `lost` one is never delivered,
  /// its sequence number is skipped (a dropped frame). \return Errc::invalid_argument.
  Status add_image(std::span<const std::byte> image, bool lost = false);
  void unplug() noexcept { plugged_ = false; }
  void replug() noexcept { plugged_ = true; }

  Status start() override;
  void stop() noexcept override;
  /// \return the next image; Errc::timeout when the images are used up (no loop) or, paced,
  ///         when the next image is not due yet;
  ///         Errc::no_device while unplugged; Errc::busy when every buffer is held.
  Result<CameraFrame> next_frame(int timeout_ms) override;
  Status release(const CameraFrame& frame) override;
  ImageFormat format() const noexcept override { return format_; }
  CameraStats stats() const noexcept override { return stats_; }
  SourceState state() const noexcept override;

 private:
  ImageFormat format_;
  const Clock& clock_;
  MonoNs period_ns_;
  MonoNs start_ns_ = 0;
  bool loop_;
  bool paced_;
  std::uint64_t start_sequence_ = 0;  // sequence_ at start(): timestamps count from there
  std::vector<std::vector<std::byte>> images_;
  std::vector<bool> lost_;
  std::array<const std::byte*, capacity::kCameraBuffers> held_{};
  std::size_t next_ = 0;
  std::uint64_t sequence_ = 0;
  std::uint32_t pending_dropped_ = 0;
  bool started_ = false;
  bool plugged_ = true;
  bool was_unplugged_ = false;
  CameraStats stats_{};
};

}  // namespace sqpose::hal
