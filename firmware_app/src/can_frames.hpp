// SPDX-License-Identifier: BSD-3-Clause
// The HAL's CAN frame and the protocol codec's frame carry the same three fields; these
// convert between them for the daemon and the simulated arm.
#pragma once

#include "sqpose/core/protocol/arm_protocol.hpp"
#include "sqpose/hal/can_link.hpp"

namespace sqpose::app {

inline protocol::Frame to_protocol(const hal::CanFrame& f) {
  protocol::Frame p;
  p.id = f.id;
  p.dlc = f.dlc;
  p.data = f.data;
  return p;
}

inline hal::CanFrame to_hal(const protocol::Frame& f) {
  hal::CanFrame h;
  h.id = f.id;
  h.dlc = f.dlc;
  h.data = f.data;
  return h;
}

}  // namespace sqpose::app
