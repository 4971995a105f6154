// SPDX-License-Identifier: BSD-3-Clause
// CameraSource over a V4L2 capture node (a UVC camera): opens by path (prefer the stable
// /dev/v4l/by-id/... link), checks it streams video capture, negotiates YUYV or GREY and
// reads back what the driver chose, maps 4 buffers (MMAP), then polls with a timeout and
// dequeues. Errored buffers (V4L2_BUF_FLAG_ERROR) and short ones are requeued and counted,
// sequence gaps are counted as dropped frames, timestamps are CLOCK_MONOTONIC. ENODEV, EIO
// or POLLERR/POLLHUP mean the camera is gone: the stream is torn down, Errc::no_device is
// reported, and later calls reopen it with exponential back-off. Buffers a consumer still
// holds at an unplug or a stop() stay mapped until released, so a frame view never
// dangles; a released frame is given back even when its requeue fails (unplug), and a
// stream does not start while so many old frames are held that a teardown could not keep
// them all (Errc::busy: release them).
// After libcamera's V4L2VideoDevice and v4l2-ctl's streaming loop (read, not copied).
// Allocation: none after start(); the buffers are the driver's. Thread-safety: one thread.
#pragma once

#include <array>
#include <cstdint>
#include <string>

#include "sqpose/hal/backoff.hpp"
#include "sqpose/hal/camera_source.hpp"
#include "sqpose/hal/capacity.hpp"
#include "sqpose/hal/clock.hpp"
#include "sqpose/hal/unique_fd.hpp"
#include "sqpose/hal/v4l2_syscalls.hpp"

struct v4l2_buffer;  // <linux/videodev2.h>, included by the implementation only

namespace sqpose::hal {

class V4l2Camera final : public CameraSource {
 public:
  struct Options {
    std::string path = "/dev/video0";
    ImageFormat requested{};  ///< Width, height and pixel format to ask for.
    MonoNs reopen_backoff_min_ns = 100 * kNsPerMs;
    MonoNs reopen_backoff_max_ns = 3'200 * kNsPerMs;
  };

  explicit V4l2Camera(Options options, V4l2Syscalls& sys = V4l2Syscalls::system(),
                      const Clock& clock = SteadyClock::instance());
  ~V4l2Camera() override;

  Status start() override;
  void stop() noexcept override;
  Result<CameraFrame> next_frame(int timeout_ms) override;
  Status release(const CameraFrame& frame) override;
  ImageFormat format() const noexcept override { return format_; }
  CameraStats stats() const noexcept override { return stats_; }
  SourceState state() const noexcept override { return state_; }
  std::uint32_t buffer_count() const noexcept { return buffer_count_; }
  /// The video node's descriptor while open (poll it for POLLIN: a frame is ready), else -1.
  int fd() const noexcept { return fd_.get(); }

 private:
  struct Buffer {
    void* data = nullptr;
    std::size_t length = 0;
    bool held = false;
  };
  /// Opens the node, negotiates the format, maps and queues the buffers, starts streaming;
  /// on an error, whatever was set up is torn down.
  Status open_device();
  Status open_node();
  Status negotiate_format();
  Status map_buffers();
  /// Opens the camera again once the back-off allows it.
  Status reopen();
  void count_sequence(const v4l2_buffer& b) noexcept;
  /// The dequeued buffer `b` as a frame the consumer holds.
  CameraFrame hold(const v4l2_buffer& b) noexcept;
  void teardown() noexcept;
  Error device_lost(int err) noexcept;
  Status queue(std::uint32_t index) noexcept;
  std::uint32_t free_orphan_slots() const noexcept;
  int xioctl(unsigned long request, void* arg) noexcept;
  /// An error of this camera, naming its node in the context.
  Error node_error(Errc code, int err, const char* detail) const noexcept;

  Options options_;
  V4l2Syscalls& sys_;
  const Clock& clock_;
  UniqueFd fd_;  // closed through sys_
  ImageFormat format_{};
  std::array<Buffer, capacity::kCameraBuffers> buffers_{};
  std::uint32_t buffer_count_ = 0;
  std::array<Buffer, capacity::kCameraOrphans> orphans_{};  // held across a stop or an unplug
  SourceState state_ = SourceState::stopped;
  CameraStats stats_{};
  bool have_sequence_ = false;
  std::uint32_t first_sequence_ = 0;
  std::uint32_t last_sequence_ = 0;
  std::uint32_t pending_dropped_ = 0;
  Backoff reopen_;
};

}  // namespace sqpose::hal
