// SPDX-License-Identifier: BSD-3-Clause
// The Kinect's control channel: "GM" commands out and their "RB" replies back over
// vendor control transfers on endpoint 0, one at a time, each tagged. A command that
// times out is sent again; a reply left over from an earlier send or session is dropped,
// so it is never taken for another command's answer. Private to hal/depth/kinect.
// Allocation: none. Thread-safety: one thread (the source's consumer).
#pragma once

#include <atomic>
#include <chrono>
#include <cstdint>
#include <span>

#include "sqpose/hal/depth_source.hpp"
#include "sqpose/hal/kinect_protocol.hpp"
#include "usb.hpp"

namespace sqpose::hal::kinect {

/// The camera answers a command with empty replies until its answer is ready, within a
/// few milliseconds; 50 polls 1 ms apart give it ample time, and bound how long a command
/// whose answer never comes holds the caller before it is sent again.
inline constexpr int kReplyPolls = 50;
inline constexpr std::chrono::milliseconds kReplyPollInterval{1};

class ControlChannel {
 public:
  /// A new session with `handle`: tags from 0, the camera taken to be responsive, and a
  /// reply an earlier session left unread dropped (it would answer the first command).
  void begin_session(libusb_device_handle* handle) noexcept;
  void end_session() noexcept { handle_ = nullptr; }

  /// One command and its reply payload (copied into reply_payload, cut to fit). A command
  /// that times out is sent again, up to kCommandAttempts times in all, with the same tag.
  /// \return the reply payload's full length; Errc::timeout (no answer to any send); the
  ///         libusb error; Errc::invalid_argument (a reply that does not answer it).
  Result<std::size_t> command(Opcode op, std::span<const std::uint16_t> payload,
                              std::span<std::uint8_t> reply_payload) noexcept;
  /// \return ok, a command error, or Errc::io if the camera refused the write.
  Status write_register(std::uint16_t reg, std::uint16_t value) noexcept;
  /// The writes in order, up to the first that fails. \return ok or that one's error.
  Status write_registers(std::span<const RegisterWrite> writes) noexcept;
  /// Replaces `calibration` with the unit's own when it gives usable constants; keeps it
  /// when its answer is refused or unusable.
  /// \return ok, or the timeout of a camera that does not answer at all (it would not
  ///         take the start sequence either).
  Status read_calibration(DepthCalibration& calibration) noexcept;

  /// Whether the last command went unanswered on every send.
  bool unresponsive() const noexcept { return unresponsive_; }
  /// Commands sent again after a timeout, over every session.
  std::uint64_t retries() const noexcept { return retries_.load(); }

 private:
  Result<std::size_t> command_once(Opcode op, std::span<const std::uint16_t> payload,
                                   std::span<std::uint8_t> reply_payload) noexcept;
  /// Polls for this command's reply into `in`. \return its length (> 0), or the error.
  Result<std::size_t> await_reply(std::span<std::uint8_t> in) noexcept;
  void drop_stale_reply() noexcept;

  libusb_device_handle* handle_ = nullptr;
  std::uint16_t tag_ = 0;
  bool unresponsive_ = false;
  std::atomic<std::uint64_t> retries_{0};  // read by stats() (any thread)
};

}  // namespace sqpose::hal::kinect
