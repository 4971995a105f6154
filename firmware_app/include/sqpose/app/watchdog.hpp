// SPDX-License-Identifier: BSD-3-Clause
// The service manager's side: readiness and the watchdog. SdNotify speaks systemd's
// sd_notify protocol (libsystemd): READY=1 after start-up, WATCHDOG=1 while the loop is
// healthy (the daemon decides; see Daemon::healthy()), STATUS= lines, STOPPING=1. Without
// NOTIFY_SOCKET (not started by systemd) every call is a no-op. NullWatchdog does nothing;
// tests count calls with their own implementation.
#pragma once

#include <cstdint>

#include "sqpose/hal/clock.hpp"

namespace sqpose::app {

class Watchdog {
 public:
  virtual ~Watchdog() = default;
  /// The interval within which kick() is expected (0: no watchdog).
  virtual hal::MonoNs interval_ns() const noexcept = 0;
  virtual void ready() noexcept = 0;
  virtual void kick() noexcept = 0;
  /// A short human-readable state ("READY", "FAULT: depth sensor", ...). Static text.
  virtual void status(const char* text) noexcept = 0;
  virtual void stopping() noexcept = 0;
};

class NullWatchdog final : public Watchdog {
 public:
  hal::MonoNs interval_ns() const noexcept override { return 0; }
  void ready() noexcept override {}
  void kick() noexcept override {}
  void status(const char*) noexcept override {}
  void stopping() noexcept override {}
};

class SdNotify final : public Watchdog {
 public:
  /// Reads WATCHDOG_USEC / WATCHDOG_PID (sd_watchdog_enabled).
  SdNotify() noexcept;
  hal::MonoNs interval_ns() const noexcept override { return interval_ns_; }
  void ready() noexcept override;
  void kick() noexcept override;
  void status(const char* text) noexcept override;
  void stopping() noexcept override;
  /// sd_notify's last return value (< 0: -errno; 0: no NOTIFY_SOCKET; > 0: sent).
  int last_result() const noexcept { return last_; }

 private:
  hal::MonoNs interval_ns_ = 0;
  int last_ = 0;
};

}  // namespace sqpose::app
