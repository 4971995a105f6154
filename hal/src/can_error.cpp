// SPDX-License-Identifier: BSD-3-Clause
#include "sqpose/hal/can_error.hpp"

namespace sqpose::hal {

const char* to_string(LinkState s) noexcept {
  switch (s) {
    case LinkState::error_active: return "error-active";
    case LinkState::error_warning: return "error-warning";
    case LinkState::error_passive: return "error-passive";
    case LinkState::bus_off: return "bus-off";
    case LinkState::down: return "down";
  }
  return "unknown";
}

namespace can_error {

namespace {
// ISO 11898-1 fault confinement thresholds on the larger of the two error counters.
LinkState state_from_counters(std::uint8_t tx, std::uint8_t rx) noexcept {
  const unsigned worst = tx > rx ? tx : rx;
  if (worst >= 128) return LinkState::error_passive;
  if (worst >= 96) return LinkState::error_warning;
  return LinkState::error_active;
}
}  // namespace

Effect apply(LinkState current, std::uint32_t classes,
             const std::array<std::uint8_t, 8>& data) noexcept {
  Effect e{current, false, (classes & kAck) != 0};
  if (current == LinkState::down) return e;

  // Order matters: a frame may carry several classes; bus-off wins over everything, and a
  // restart is the only way out of bus-off.
  if (classes & kBusOff) {
    e.entered_bus_off = current != LinkState::bus_off;
    e.state = LinkState::bus_off;
    return e;
  }
  if (classes & kRestarted) {
    e.state = LinkState::error_active;
    return e;
  }
  if (current == LinkState::bus_off) return e;  // nothing else leaves bus-off

  if (classes & kCrtl) {
    const std::uint8_t c = data[1];
    if (c & (kCrtlRxPassive | kCrtlTxPassive)) {
      e.state = LinkState::error_passive;
      return e;
    }
    if (c & (kCrtlRxWarning | kCrtlTxWarning)) {
      e.state = LinkState::error_warning;
      return e;
    }
    if (c & kCrtlActive) {
      e.state = LinkState::error_active;
      return e;
    }
    // Only overflow bits: fall through to the counters, if the frame has them.
  }
  if (classes & kCnt) {
    // Counters alone (no controller class): derive the state from them.
    e.state = state_from_counters(data[6], data[7]);
  }
  return e;
}

}  // namespace can_error
}  // namespace sqpose::hal
