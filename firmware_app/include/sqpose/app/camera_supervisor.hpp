// SPDX-License-Identifier: BSD-3-Clause
// The daemon's colour camera: started with the daemon, every ready frame dequeued (the
// newest kept for tracking, the one before requeued), a failure or a silent camera made a
// camera fault (PM_Status FaultFlags) and retried with back-off until frames come again.
// The pose pipeline uses depth only: a camera fault degrades the module, nothing more.
// No allocation; one thread (the daemon's).
#pragma once

#include <cstdint>

#include "sqpose/app/log.hpp"
#include "sqpose/core/status.hpp"
#include "sqpose/hal/backoff.hpp"
#include "sqpose/hal/camera_source.hpp"
#include "sqpose/hal/clock.hpp"

namespace sqpose::app {

struct DaemonStats;

/// Start attempts after a failure: this long after the first, doubling to the configured
/// maximum ([camera] retry_max_ms).
inline constexpr hal::MonoNs kCameraRetryMinNs = 100 * hal::kNsPerMs;

class CameraSupervisor {
 public:
  /// camera nullptr: no colour camera (never a fault). The timeouts are [camera]'s
  /// frame_timeout_ms and retry_max_ms. `stats` gets the camera_* counters.
  CameraSupervisor(hal::CameraSource* camera, int frame_timeout_ms, int retry_max_ms, const Log& log,
                   DaemonStats& stats) noexcept;
  CameraSupervisor(const CameraSupervisor&) = delete;
  CameraSupervisor& operator=(const CameraSupervisor&) = delete;

  bool present() const noexcept { return camera_ != nullptr; }
  /// True from a failure until the next frame (the camera fault).
  bool faulted() const noexcept { return fault_; }
  /// The newest frame (held until a newer one arrives, the camera fails or stop()), or
  /// nullptr.
  const hal::CameraFrame* latest() const noexcept { return have_frame_ ? &frame_ : nullptr; }
  /// When poll() must run for the next start attempt (INT64_MAX when none is pending).
  hal::MonoNs next_retry_ns() const noexcept;

  /// One start attempt (a failure is a fault, retried by poll()).
  void start(hal::MonoNs now);
  /// Every ready frame, then the frame timeout; a stopped camera is started when its retry
  /// is due.
  void poll(hal::MonoNs now);
  /// CLEAR_FAULTS: a camera in fault is retried at the next poll().
  void retry_now(hal::MonoNs now) noexcept;
  /// Releases the held frame and stops the camera.
  void stop() noexcept;

 private:
  void failed(hal::MonoNs now, const char* why, Errc code);
  void release_frame() noexcept;

  hal::CameraSource* camera_;
  int frame_timeout_ms_;
  int retry_max_ms_;
  const Log& log_;
  DaemonStats& stats_;
  bool started_ = false;
  bool fault_ = false;
  bool have_frame_ = false;
  hal::CameraFrame frame_{};
  hal::MonoNs last_frame_ns_ = 0;  ///< last good frame (or the start)
  /// The start retries: kCameraRetryMinNs on entering the fault, doubling to
  /// [camera] retry_max_ms (the first wait is the minimum even when the maximum is lower).
  hal::Backoff backoff_;
};

}  // namespace sqpose::app
