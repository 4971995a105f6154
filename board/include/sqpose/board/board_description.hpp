// SPDX-License-Identifier: BSD-3-Clause
// One board's wiring as data: its GPIO lines (found by name: the device tree's
// gpio-line-names), their direction, polarity, bias and edges, and the names of its CAN
// interface, camera node and Kinect. A second board is a second description; code never
// holds line offsets or chip numbers.
#pragma once

#include <cstdint>
#include <span>
#include <string_view>

#include "sqpose/core/status.hpp"

namespace sqpose::board {

enum class LineDirection : std::uint8_t { output, input };
enum class EdgeDetect : std::uint8_t { none, rising, falling, both };
enum class Bias : std::uint8_t { as_is, pull_up, pull_down, disabled };

struct LineSpec {
  const char* name;              ///< The line's name on the board (gpio-line-names).
  LineDirection direction;
  bool active_low = false;       ///< Logical "active" is the low electrical level.
  Bias bias = Bias::as_is;
  bool initial_active = false;   ///< Outputs: the level driven at open.
  EdgeDetect edges = EdgeDetect::none;  ///< Inputs: which edges become events.
  std::uint32_t debounce_ms = 0; ///< Inputs: edges closer than this to the last are ignored.
};

struct BoardDescription {
  const char* name;
  const char* gpio_consumer;     ///< Shown by gpioinfo as the lines' user.
  std::span<const LineSpec> lines;
  const char* can_interface;
  const char* camera_node;       ///< Prefer /dev/v4l/by-id/... (stable across replugs).
  const char* kinect_serial;     ///< nullptr: the first Kinect found.
};

/// Checks a description: at most hal::capacity::kMaxGpioLines lines, names present and
/// unique, no edges or debounce on outputs. \return ok or Errc::invalid_argument.
Status validate(const BoardDescription& board) noexcept;

/// The index of the line called `name`, or -1.
int find_line(const BoardDescription& board, std::string_view name) noexcept;

/// The reference board: the wheelchair's onboard computer with the perception module.
///  - SQ_STATUS_LED: status LED (blink patterns: boot, ready, tracking, fault).
///  - SQ_SENSOR_PWR_EN: load switch on the Kinect's 12 V, to power-cycle a wedged sensor.
///  - SQ_ESTOP: e-stop monitor. A normally-closed contact to ground with a pull-up: closed
///    reads low (run); pressed or a broken wire reads high (stop). Monitoring only: the
///    stop itself is hard-wired into the arm's power chain.
///  - SQ_CAPTURE_TRIG: "capture now" from the arm controller; the edge's timestamp tags
///    the request.
const BoardDescription& reference_board() noexcept;

}  // namespace sqpose::board
