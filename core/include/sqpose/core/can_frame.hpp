// SPDX-License-Identifier: BSD-3-Clause
// The one CAN frame type: what a CanLink sends and receives (hal) and what the arm
// protocol's codec encodes and decodes (core/protocol). A plain value, no OS.
#pragma once

#include <array>
#include <cstdint>

namespace sqpose {

inline constexpr std::uint16_t kCanMaxStdId = 0x7FF;
inline constexpr std::uint8_t kCanMaxDlc = 8;

/// One classic CAN 2.0A data frame. Remote frames and 29-bit identifiers are not part of
/// the arm protocol: links reject them on receive and refuse them on send. A default frame
/// has no data (dlc 0); the protocol's encoders set dlc 8.
struct CanFrame {
  std::uint16_t id = 0;   ///< 11-bit identifier, 0..0x7FF.
  std::uint8_t dlc = 0;   ///< Data length, 0..8.
  std::array<std::uint8_t, 8> data{};

  constexpr bool valid() const noexcept { return id <= kCanMaxStdId && dlc <= kCanMaxDlc; }
  friend constexpr bool operator==(const CanFrame& a, const CanFrame& b) noexcept {
    if (a.id != b.id || a.dlc != b.dlc) return false;
    for (std::uint8_t i = 0; i < a.dlc && i < kCanMaxDlc; ++i) {
      if (a.data[i] != b.data[i]) return false;
    }
    return true;  // bytes past dlc are not part of the frame
  }
};

}  // namespace sqpose
