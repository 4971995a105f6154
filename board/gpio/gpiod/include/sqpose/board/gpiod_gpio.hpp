// SPDX-License-Identifier: BSD-3-Clause
// hal::Gpio over libgpiod's C API, version 1.6 (Debian 12; kernel GPIO uAPI v1). Lines
// are found by name across all chips (gpiod_line_find), requested with the board's
// direction, polarity (ACTIVE_LOW: values are logical) and bias; inputs with edges are
// requested for events and read through their event descriptors with poll(). uAPI v1 has
// no kernel debounce: edges closer than the line's debounce_ms to the previous accepted
// edge are dropped in software (and counted). Event timestamps are CLOCK_MONOTONIC on
// Linux >= 5.7. libgpiod 2.x (a different API) is not supported yet: CMake says so.
// Allocation: none after open(). Thread-safety: one thread.
#pragma once

#include <array>
#include <cstdint>

#include "sqpose/board/board_description.hpp"
#include "sqpose/hal/capacity.hpp"
#include "sqpose/hal/gpio.hpp"

struct gpiod_line;

namespace sqpose::board {

class GpiodGpio final : public hal::Gpio {
 public:
  GpiodGpio() = default;
  ~GpiodGpio() override;

  /// Finds and requests every line of the board.
  /// \return ok; Errc::invalid_argument (bad description); Errc::not_found (a line name
  ///         the system does not have: missing_line() names it); Errc::busy (a line is
  ///         in use by another consumer); Errc::io (sys_errno set). On failure nothing
  ///         stays requested.
  Status open(const BoardDescription& board);
  void close() noexcept;
  const char* missing_line() const noexcept { return missing_; }
  std::uint64_t debounced() const noexcept { return debounced_; }

  Result<hal::GpioLine> line(std::string_view name) const override;
  Status set(hal::GpioLine line, bool active) override;
  Result<bool> get(hal::GpioLine line) override;
  Result<hal::GpioEvent> wait_event(int timeout_ms) override;

 private:
  const BoardDescription* board_ = nullptr;
  std::array<gpiod_line*, hal::capacity::kMaxGpioLines> lines_{};
  std::array<std::int64_t, hal::capacity::kMaxGpioLines> last_edge_ns_{};
  const char* missing_ = nullptr;
  std::uint64_t debounced_ = 0;
};

}  // namespace sqpose::board
