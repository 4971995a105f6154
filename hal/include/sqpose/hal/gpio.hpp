// SPDX-License-Identifier: BSD-3-Clause
// GPIO lines by name: outputs (status LED, sensor power), inputs with edge events
// (e-stop, capture trigger). Values are logical ("active"), polarity is the board's
// business. Implementations: GpiodGpio (board/gpio/gpiod, libgpiod), MockGpio
// (board/gpio/mock).
#pragma once

#include <cstdint>
#include <string_view>

#include "sqpose/core/status.hpp"
#include "sqpose/hal/clock.hpp"

namespace sqpose::hal {

/// A line's handle: its index in the board description the Gpio was opened with.
using GpioLine = std::uint8_t;

enum class Edge : std::uint8_t { rising, falling };

/// One edge on an input line; `active` is the logical level after the edge.
struct GpioEvent {
  GpioLine line = 0;
  Edge edge = Edge::rising;
  bool active = false;
  MonoNs timestamp_ns = 0;  ///< CLOCK_MONOTONIC (the kernel's event stamp on Linux >= 5.7).
};

class Gpio {
 public:
  virtual ~Gpio() = default;
  Gpio() = default;
  Gpio(const Gpio&) = delete;
  Gpio& operator=(const Gpio&) = delete;

  /// The handle of a line by its board name. \return Errc::not_found for an unknown name.
  virtual Result<GpioLine> line(std::string_view name) const = 0;

  /// Drives an output. \return Errc::invalid_argument for an input or unknown line.
  virtual Status set(GpioLine line, bool active) = 0;
  /// Reads a line's logical level (inputs, and outputs read back).
  virtual Result<bool> get(GpioLine line) = 0;

  /// The next edge on any input that asked for edges, waiting at most timeout_ms.
  /// \return the event or Errc::timeout.
  virtual Result<GpioEvent> wait_event(int timeout_ms) = 0;
};

}  // namespace sqpose::hal
