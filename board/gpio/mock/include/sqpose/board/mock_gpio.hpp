// SPDX-License-Identifier: BSD-3-Clause
// hal::Gpio for host tests and the simulated board: the lines of a board description,
// outputs that remember what was driven, inputs whose level the script sets, and scripted
// edges delivered at their time on the given Clock (a ManualClock jumps to them: no
// sleeping). Edge detection and debounce follow the line's description, as on hardware.
// Allocation: none.
#pragma once

#include <array>
#include <cstdint>

#include "sqpose/board/board_description.hpp"
#include "sqpose/hal/capacity.hpp"
#include "sqpose/hal/clock.hpp"
#include "sqpose/hal/gpio.hpp"

namespace sqpose::board {

class MockGpio final : public hal::Gpio {
 public:
  explicit MockGpio(const hal::Clock& clock) noexcept : clock_(clock) {}

  /// Takes the board's lines; outputs start at their initial level, inputs inactive.
  /// \return ok or Errc::invalid_argument (bad description).
  Status open(const BoardDescription& board);

  /// The input changes to `active` at `at_ns` (scripts in time order).
  /// \return Errc::invalid_argument for an output or unknown line,
  ///         Errc::capacity_exceeded when the script is full.
  Status schedule(std::string_view line, bool active, hal::MonoNs at_ns);
  /// What an output was last driven to (for checks). -1 for an unknown line.
  int driven(std::string_view line) const noexcept;
  std::uint32_t writes(std::string_view line) const noexcept;
  std::uint64_t debounced() const noexcept { return debounced_; }

  Result<hal::GpioLine> line(std::string_view name) const override;
  Status set(hal::GpioLine line, bool active) override;
  Result<bool> get(hal::GpioLine line) override;
  Result<hal::GpioEvent> wait_event(int timeout_ms) override;

 private:
  struct Change {
    hal::GpioLine line;
    bool active;
    hal::MonoNs at_ns;
  };
  const hal::Clock& clock_;
  const BoardDescription* board_ = nullptr;
  std::array<bool, hal::capacity::kMaxGpioLines> level_{};
  std::array<std::uint32_t, hal::capacity::kMaxGpioLines> writes_{};
  std::array<hal::MonoNs, hal::capacity::kMaxGpioLines> last_edge_ns_{};
  std::array<Change, hal::capacity::kMockGpioEvents> script_{};
  std::size_t head_ = 0, count_ = 0;
  std::uint64_t debounced_ = 0;
};

}  // namespace sqpose::board
