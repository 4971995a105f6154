// SPDX-License-Identifier: BSD-3-Clause
// The one time base of the HAL: CLOCK_MONOTONIC nanoseconds. Backends that wait or back
// off read a Clock so tests can drive them on simulated time (ManualClock).
#pragma once

#include <cstdint>

namespace sqpose::hal {

/// Monotonic nanoseconds (CLOCK_MONOTONIC on Linux). Never goes backwards.
using MonoNs = std::int64_t;

inline constexpr MonoNs kNsPerMs = 1'000'000;

class Clock {
 public:
  virtual ~Clock() = default;
  virtual MonoNs now_ns() const noexcept = 0;
  /// Waits `d` ns (a simulated clock just moves on). Used for pacing and back-off only.
  virtual void sleep_ns(MonoNs d) const noexcept = 0;
};

/// CLOCK_MONOTONIC (defined in hal/src/clock.cpp).
class SteadyClock final : public Clock {
 public:
  MonoNs now_ns() const noexcept override;
  void sleep_ns(MonoNs d) const noexcept override;
  /// The process-wide instance backends use when no clock is given.
  static const SteadyClock& instance() noexcept;
};

/// A clock that moves only when told to. For tests and the simulated board.
class ManualClock final : public Clock {
 public:
  explicit ManualClock(MonoNs start = 0) noexcept : now_(start) {}
  MonoNs now_ns() const noexcept override { return now_; }
  void sleep_ns(MonoNs d) const noexcept override {
    if (d > 0) now_ += d;
  }
  void advance_ns(MonoNs d) noexcept { now_ += d; }
  void advance_ms(std::int64_t ms) noexcept { now_ += ms * kNsPerMs; }

 private:
  mutable MonoNs now_;
};

/// Milliseconds from `clock`'s now until `deadline`, rounded up so a poll() given it never
/// wakes early; 0 once the deadline has passed, at most a minute (a poll timeout is an int).
inline int remaining_ms(const Clock& clock, MonoNs deadline) noexcept {
  constexpr MonoNs kMaxMs = 60'000;
  const MonoNs left = deadline - clock.now_ns();
  if (left <= 0) return 0;
  const MonoNs ms = (left + kNsPerMs - 1) / kNsPerMs;
  return ms > kMaxMs ? static_cast<int>(kMaxMs) : static_cast<int>(ms);
}

}  // namespace sqpose::hal
