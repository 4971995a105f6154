// SPDX-License-Identifier: BSD-3-Clause
#include "sqpose/hal/image_sequence_camera.hpp"

namespace sqpose::hal {

ImageSequenceCamera::ImageSequenceCamera(ImageFormat format, const Clock& clock,
                                         MonoNs frame_period_ns, bool loop, bool paced)
    : format_(format), clock_(clock), period_ns_(frame_period_ns), loop_(loop), paced_(paced) {
  if (format_.bytes_per_line == 0) format_.bytes_per_line = format_.width * bytes_per_pixel(format_.pixel_format);
  if (format_.size_image == 0) format_.size_image = format_.bytes_per_line * format_.height;
}

Status ImageSequenceCamera::add_image(std::span<const std::byte> image, bool lost) {
  if (image.size() != format_.size_image) return Status(Errc::invalid_argument, "image size does not match the format");
  images_.emplace_back(image.begin(), image.end());
  lost_.push_back(lost);
  return Status();
}

SourceState ImageSequenceCamera::state() const noexcept {
  if (!started_) return SourceState::stopped;
  return plugged_ ? SourceState::streaming : SourceState::disconnected;
}

Status ImageSequenceCamera::start() {
  if (!plugged_) return Status(Errc::not_found, "no such video device node");
  started_ = true;
  start_ns_ = clock_.now_ns();
  start_sequence_ = sequence_;
  return Status();
}

void ImageSequenceCamera::stop() noexcept {
  started_ = false;
  held_ = {};
}

Result<CameraFrame> ImageSequenceCamera::next_frame(int /*timeout_ms*/) {
  if (!started_) return unexpected(Errc::unavailable, "camera not started");
  if (!plugged_) {
    if (!was_unplugged_) ++stats_.disconnects;
    was_unplugged_ = true;
    held_ = {};  // the buffers went with the device (the images themselves stay valid)
    return unexpected(Errc::no_device, "camera unplugged");
  }
  if (was_unplugged_) {
    was_unplugged_ = false;
    ++stats_.reopens;
  }
  std::size_t slot = held_.size();
  for (std::size_t i = 0; i < held_.size(); ++i) {
    if (!held_[i]) {
      slot = i;
      break;
    }
  }
  if (slot == held_.size()) return unexpected(Errc::busy, "every camera buffer is held; release frames");
  const auto due = [this](std::uint64_t seq) { return start_ns_ + static_cast<MonoNs>(seq - start_sequence_) * period_ns_; };
  // Lost images are skipped here; their count goes out with the next delivered frame.
  for (;;) {
    if (next_ >= images_.size()) {
      if (!loop_ || images_.empty()) {
        ++stats_.timeouts;
        return unexpected(Errc::timeout, "no more images");
      }
      next_ = 0;
    }
    if (!lost_[next_]) break;
    ++next_;
    ++sequence_;
    ++pending_dropped_;
    ++stats_.dropped;
  }
  // Paced: the lost images before it are already skipped (and counted) when it is not due.
  if (paced_ && clock_.now_ns() < due(sequence_)) {
    ++stats_.timeouts;
    return unexpected(Errc::timeout, "no camera frame due yet");
  }
  const std::uint32_t dropped = pending_dropped_;
  pending_dropped_ = 0;
  const std::vector<std::byte>& img = images_[next_++];
  held_[slot] = img.data();
  ++stats_.frames;
  CameraFrame f;
  f.data = img;
  f.format = format_;
  f.sequence = sequence_;
  f.timestamp_ns = due(sequence_);
  f.dropped_before = dropped;
  f.slot = static_cast<std::uint32_t>(slot);
  ++sequence_;
  return f;
}

Status ImageSequenceCamera::release(const CameraFrame& frame) {
  if (frame.slot >= held_.size() || held_[frame.slot] != frame.data.data()) {
    return Status(Errc::invalid_argument, "frame is not held");
  }
  held_[frame.slot] = nullptr;
  return Status();
}

}  // namespace sqpose::hal
