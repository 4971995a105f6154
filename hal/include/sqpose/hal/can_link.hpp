// SPDX-License-Identifier: BSD-3-Clause
// The CAN link to the arm controller: classic CAN 2.0A data frames (11-bit identifiers,
// 0..8 data bytes), receive filters, the controller's health as a LinkState, and counters
// for everything that was dropped. Errors are values; nothing here knows Linux.
// Implementations: SocketCanLink (hal/can/socketcan), MockCanBus ends (hal/can/mock).
#pragma once

#include <array>
#include <cstdint>
#include <span>

#include "sqpose/core/can_frame.hpp"
#include "sqpose/core/status.hpp"

namespace sqpose::hal {

/// The frame type is core's (the protocol codec uses the same one).
using sqpose::CanFrame;
using sqpose::kCanMaxDlc;
using sqpose::kCanMaxStdId;

/// Accept a frame when (frame.id & mask) == (id & mask). A link with no filter receives
/// every data frame; set_filters() with an empty list makes it receive nothing.
struct CanFilter {
  std::uint16_t id = 0;
  std::uint16_t mask = kCanMaxStdId;
  constexpr bool matches(std::uint16_t frame_id) const noexcept {
    return (frame_id & mask) == (id & mask);
  }
};

/// The controller's state as the bus reports it (ISO 11898-1 fault confinement), plus
/// `down` when the link itself is gone (interface removed, peer closed).
enum class LinkState : std::uint8_t {
  error_active,   ///< Normal: error counters below 96.
  error_warning,  ///< A counter reached 96: still sending, the bus is noisy.
  error_passive,  ///< A counter reached 128: sending, but may not signal errors.
  bus_off,        ///< TX counter passed 255: the controller is off the bus until restart.
  down,           ///< The interface or device is gone; nothing is sent or received.
};
const char* to_string(LinkState s) noexcept;

/// Cumulative counters since open. Each dropped or refused frame lands in exactly one.
struct CanStats {
  std::uint64_t rx_frames = 0;      ///< Data frames delivered by receive().
  std::uint64_t tx_frames = 0;      ///< Frames handed to the controller/bus.
  std::uint64_t rx_filtered = 0;    ///< Valid frames not matching any filter.
  std::uint64_t rx_rejected = 0;    ///< Malformed input: DLC > 8, 29-bit id, RTR, short read.
  std::uint64_t rx_overflow = 0;    ///< Frames the receive queue dropped (SO_RXQ_OVFL).
  std::uint64_t tx_queue_full = 0;  ///< send() calls that gave up on a full TX queue.
  std::uint64_t error_frames = 0;   ///< Error frames seen (each may change the state).
  std::uint64_t bus_off_events = 0; ///< Entries into bus_off.
  std::uint64_t no_ack = 0;         ///< "No ACK" errors: alone on the bus or unplugged.
};

class CanLink {
 public:
  virtual ~CanLink() = default;
  CanLink() = default;
  CanLink(const CanLink&) = delete;
  CanLink& operator=(const CanLink&) = delete;

  /// Queues one frame. Waits at most timeout_ms (0 = try once) for room in the TX queue.
  /// \return ok; Errc::invalid_argument for an invalid frame (nothing sent);
  ///         Errc::busy if the TX queue stayed full; Errc::no_device if the link is gone;
  ///         Errc::io for any other failure (sys_errno set).
  virtual Status send(const CanFrame& frame, int timeout_ms) = 0;

  /// The next data frame that passes the filters, waiting at most timeout_ms (0 = poll).
  /// Error frames update state() and malformed frames are counted; neither is returned.
  /// \return the frame; Errc::timeout if none arrived; Errc::no_device if the link is gone.
  virtual Result<CanFrame> receive(int timeout_ms) = 0;

  /// Replaces the receive filters (at most capacity::kMaxCanFilters).
  /// \return ok or Errc::capacity_exceeded (filters unchanged).
  virtual Status set_filters(std::span<const CanFilter> filters) = 0;

  virtual LinkState state() const noexcept = 0;
  virtual CanStats stats() const noexcept = 0;
};

}  // namespace sqpose::hal
