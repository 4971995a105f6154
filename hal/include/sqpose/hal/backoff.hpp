// SPDX-License-Identifier: BSD-3-Clause
// Exponential back-off for reopening a device that went away: the first retry waits the
// minimum delay, each failed retry doubles it up to the maximum, a success starts it over.
// Driven by a Clock's time (the caller passes now), so tests run it on a ManualClock.
// Used by the Kinect driver, V4l2Camera and the daemon's camera supervisor.
// Allocation: none. Thread-safety: one thread.
#pragma once

#include "sqpose/hal/clock.hpp"

namespace sqpose::hal {

class Backoff {
 public:
  constexpr Backoff(MonoNs min_ns, MonoNs max_ns) noexcept : min_ns_(min_ns), max_ns_(max_ns) {}

  /// Whether a retry may be made at `now` (true until the first failure).
  constexpr bool due(MonoNs now) const noexcept { return now >= next_ns_; }

  /// An attempt failed at `now`: the next one is due after the minimum delay if this is
  /// the first failure since reset(), else after twice the last delay (at most the maximum).
  /// \return the delay chosen.
  constexpr MonoNs fail(MonoNs now) noexcept {
    delay_ns_ = delay_ns_ == 0 ? min_ns_ : (delay_ns_ * 2 < max_ns_ ? delay_ns_ * 2 : max_ns_);
    next_ns_ = now + delay_ns_;
    return delay_ns_;
  }

  /// The device works again: the next failure waits the minimum delay. When the next retry
  /// is due is left as it was.
  constexpr void reset() noexcept { delay_ns_ = 0; }

  /// Makes the next retry due at `t` (e.g. at once, on request), the delay kept.
  constexpr void retry_at(MonoNs t) noexcept { next_ns_ = t; }

  /// When the next retry is due (0 before the first failure).
  constexpr MonoNs next_ns() const noexcept { return next_ns_; }
  /// The delay chosen by the last fail() (0 after reset()).
  constexpr MonoNs delay_ns() const noexcept { return delay_ns_; }
  constexpr MonoNs max_ns() const noexcept { return max_ns_; }

 private:
  MonoNs min_ns_;
  MonoNs max_ns_;
  MonoNs delay_ns_ = 0;
  MonoNs next_ns_ = 0;
};

}  // namespace sqpose::hal
