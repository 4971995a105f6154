// SPDX-License-Identifier: BSD-3-Clause
// DepthSource for a Kinect v1 (model 1414) camera over libusb, without libfreenect:
// finds 045e:02ae (by serial when several are attached), detaches the kernel's
// gspca_kinect driver, claims interface 0, reads the unit's depth calibration (zero plane
// and const_shift; the documented fallback when its answer is unusable), writes the
// depth-start registers (a command that times out is sent again, up to three times in
// all; one left unanswered by all three fails open() or start() with Errc::timeout) and streams
// isochronous transfers from endpoint 0x82 into the reassembler,
// which fills a fixed ring of frames. An unplug (LIBUSB_TRANSFER_NO_DEVICE or
// LIBUSB_ERROR_NO_DEVICE) is reported as Errc::no_device; later next_frame() calls try to
// reopen the camera with exponential back-off and resume streaming when it returns.
//
// Allocation: in the constructor (ring, reassembler), open() and start() (transfers,
// their buffers, the event thread); none per frame. Thread-safety: one consumer thread;
// a private thread runs libusb's event loop.
#pragma once

#include <cstdint>
#include <memory>
#include <span>

#include "sqpose/hal/clock.hpp"
#include "sqpose/hal/depth_source.hpp"

namespace sqpose::hal {

struct KinectInfo {
  std::uint8_t bus = 0;
  std::uint8_t address = 0;
  std::uint16_t bcd_device = 0;
  char serial[32] = {};
};

class KinectDepthSource final : public DepthSource {
 public:
  struct Options {
    const char* serial = nullptr;  ///< Pick this unit; nullptr = the first one found.
    bool read_calibration = true;  ///< Ask the unit for its constants at open().
    MonoNs reopen_backoff_min_ns = 100 * kNsPerMs;
    MonoNs reopen_backoff_max_ns = 3'200 * kNsPerMs;
  };

  explicit KinectDepthSource(Options options, const Clock& clock = SteadyClock::instance());
  ~KinectDepthSource() override;

  /// Finds, opens and claims the camera and reads its calibration.
  /// \return ok; Errc::no_device (no 045e:02ae with that serial); Errc::unavailable (a
  ///         camera that is not a 1414, or no permission); Errc::busy (claimed by another
  ///         program); Errc::timeout (a calibration command left unanswered by all
  ///         kinect::kCommandAttempts sends); Errc::io (sys_errno holds the libusb error).
  Status open();
  void close() noexcept;

  /// Submits the iso transfers and starts the depth stream. Opens first if needed.
  Status start() override;
  void stop() noexcept override;
  Result<DepthFrame> next_frame(int timeout_ms) override;
  void release(const DepthFrame& frame) noexcept override;
  const DepthCalibration& calibration() const noexcept override;
  DepthStats stats() const noexcept override;
  SourceState state() const noexcept override;

  /// Lists the attached Kinect v1 cameras. \return how many were written, or Errc::io.
  static Result<std::size_t> list(std::span<KinectInfo> out);

 private:
  struct Impl;
  std::unique_ptr<Impl> impl_;
};

}  // namespace sqpose::hal
