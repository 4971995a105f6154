// SPDX-License-Identifier: BSD-3-Clause
// Turns a SocketCAN error frame (CAN_ERR_FLAG set; class bits in the id, details in the
// data bytes, include/uapi/linux/can/error.h) into a LinkState transition. Pure, so the
// SocketCAN backend and the mock bus share one rule. The constants mirror the kernel's
// and hal/can/socketcan/ static_asserts that they match <linux/can/error.h>.
#pragma once

#include <array>
#include <cstdint>

#include "sqpose/hal/can_link.hpp"

namespace sqpose::hal::can_error {

// Error classes (bits of can_id & CAN_ERR_MASK).
inline constexpr std::uint32_t kTxTimeout = 0x001;  ///< TX timeout (by netdevice driver)
inline constexpr std::uint32_t kLostArb = 0x002;    ///< lost arbitration, data[0]
inline constexpr std::uint32_t kCrtl = 0x004;       ///< controller problems, data[1]
inline constexpr std::uint32_t kProt = 0x008;       ///< protocol violations, data[2..3]
inline constexpr std::uint32_t kTrx = 0x010;        ///< transceiver status, data[4]
inline constexpr std::uint32_t kAck = 0x020;        ///< no ACK on transmission
inline constexpr std::uint32_t kBusOff = 0x040;     ///< bus off
inline constexpr std::uint32_t kBusError = 0x080;   ///< bus error
inline constexpr std::uint32_t kRestarted = 0x100;  ///< controller restarted
inline constexpr std::uint32_t kCnt = 0x200;        ///< TX/RX error counters in data[6]/[7]

// data[1] bits for kCrtl.
inline constexpr std::uint8_t kCrtlRxOverflow = 0x01;
inline constexpr std::uint8_t kCrtlTxOverflow = 0x02;
inline constexpr std::uint8_t kCrtlRxWarning = 0x04;
inline constexpr std::uint8_t kCrtlTxWarning = 0x08;
inline constexpr std::uint8_t kCrtlRxPassive = 0x10;
inline constexpr std::uint8_t kCrtlTxPassive = 0x20;
inline constexpr std::uint8_t kCrtlActive = 0x40;  ///< back to error-active (kernel >= 5.x)

/// The error classes a link subscribes to (CAN_RAW_ERR_FILTER). Bus errors and protocol
/// violations are left out: they flood (one per bit error) and say nothing about the state.
inline constexpr std::uint32_t kSubscribed =
    kTxTimeout | kCrtl | kTrx | kAck | kBusOff | kRestarted | kCnt;

/// What one error frame did.
struct Effect {
  LinkState state;       ///< The state after the frame.
  bool entered_bus_off;  ///< The frame moved the link into bus_off.
  bool no_ack;           ///< The frame reports a missing ACK.
};

/// Applies one error frame. `classes` is can_id & CAN_ERR_MASK. A frame that says nothing
/// about the state (e.g. only a TX timeout) leaves it unchanged. `down` is sticky: only
/// reopening a link leaves it.
Effect apply(LinkState current, std::uint32_t classes,
             const std::array<std::uint8_t, 8>& data) noexcept;

}  // namespace sqpose::hal::can_error
