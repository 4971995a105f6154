// SPDX-License-Identifier: BSD-3-Clause
// The daemon's colour camera: see camera_supervisor.hpp.
#include "sqpose/app/camera_supervisor.hpp"

#include <algorithm>
#include <limits>

#include "sqpose/app/daemon.hpp"
#include "sqpose/hal/capacity.hpp"

namespace sqpose::app {

CameraSupervisor::CameraSupervisor(hal::CameraSource* camera, int frame_timeout_ms, int retry_max_ms, const Log& log,
                                   DaemonStats& stats) noexcept
    : camera_(camera),
      frame_timeout_ms_(frame_timeout_ms),
      retry_max_ms_(retry_max_ms),
      log_(log),
      stats_(stats),
      backoff_(kCameraRetryMinNs, retry_max_ms * hal::kNsPerMs) {}

hal::MonoNs CameraSupervisor::next_retry_ns() const noexcept {
  return camera_ && !started_ ? backoff_.next_ns() : std::numeric_limits<hal::MonoNs>::max();
}

void CameraSupervisor::start(hal::MonoNs now) {
  ++stats_.camera_start_attempts;
  const Status s = camera_->start();
  if (!s.ok()) {
    failed(now, s.detail(), s.code());
    return;
  }
  started_ = true;
  last_frame_ns_ = now;
  const hal::ImageFormat f = camera_->format();
  log_.write(Level::notice, "camera: streaming %ux%u %s", f.width, f.height, hal::to_string(f.pixel_format));
}

void CameraSupervisor::poll(hal::MonoNs now) {
  if (!camera_) return;
  if (!started_) {
    if (backoff_.due(now)) start(now);
    return;
  }
  // Every frame that is ready (bounded: the driver has at most kCameraBuffers); the
  // newest is kept, the one before goes back to the driver.
  for (std::uint32_t i = 0; i <= hal::capacity::kCameraBuffers; ++i) {
    auto f = camera_->next_frame(0);
    if (!f) {
      const Errc e = f.error().code;
      if (e == Errc::timeout || e == Errc::busy) break;
      failed(now, f.error().detail, e);
      return;
    }
    ++stats_.camera_frames;
    stats_.camera_dropped += f->dropped_before;
    release_frame();
    frame_ = *f;
    have_frame_ = true;
    last_frame_ns_ = now;
    if (fault_) {
      fault_ = false;
      backoff_.reset();
      log_.write(Level::notice, "camera: frames again");
    }
  }
  if (now - last_frame_ns_ > frame_timeout_ms_ * hal::kNsPerMs) {
    failed(now, "no camera frame within [camera] frame_timeout_ms", Errc::timeout);
  }
}

void CameraSupervisor::retry_now(hal::MonoNs now) noexcept {
  if (camera_ && fault_) backoff_.retry_at(now);
}

void CameraSupervisor::stop() noexcept {
  release_frame();
  if (camera_ && started_) camera_->stop();
  started_ = false;
}

void CameraSupervisor::failed(hal::MonoNs now, const char* why, Errc code) {
  release_frame();
  if (started_) camera_->stop();
  started_ = false;
  const bool entering_fault = !fault_;
  if (entering_fault) backoff_.reset();
  const hal::MonoNs delay_ns = backoff_.fail(now);
  if (entering_fault) {
    ++stats_.camera_faults;
    fault_ = true;
    log_.write(Level::warning, "camera fault: %s (%s); retrying from %lld ms, backing off to %d ms", why,
               to_string(code), static_cast<long long>(delay_ns / hal::kNsPerMs), retry_max_ms_);
  } else {
    log_.write(Level::debug, "camera: retry failed: %s; next in %lld ms", why,
               static_cast<long long>(delay_ns / hal::kNsPerMs));
  }
}

void CameraSupervisor::release_frame() noexcept {
  if (!have_frame_) return;
  have_frame_ = false;
  // After an unplug the source may no longer know the buffer: nothing to requeue then.
  (void)camera_->release(frame_);
}

}  // namespace sqpose::app
