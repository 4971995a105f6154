// SPDX-License-Identifier: BSD-3-Clause
#include "sqpose/app/watchdog.hpp"

#include <systemd/sd-daemon.h>

#include <cstdio>

namespace sqpose::app {

SdNotify::SdNotify() noexcept {
  std::uint64_t usec = 0;
  if (sd_watchdog_enabled(0, &usec) > 0) interval_ns_ = static_cast<hal::MonoNs>(usec) * 1000;
}

void SdNotify::ready() noexcept { last_ = sd_notify(0, "READY=1"); }
void SdNotify::kick() noexcept { last_ = sd_notify(0, "WATCHDOG=1"); }
void SdNotify::stopping() noexcept { last_ = sd_notify(0, "STOPPING=1"); }
void SdNotify::status(const char* text) noexcept {
  char buf[160];
  std::snprintf(buf, sizeof buf, "STATUS=%s", text);
  last_ = sd_notify(0, buf);
}

}  // namespace sqpose::app
