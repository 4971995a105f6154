// SPDX-License-Identifier: BSD-3-Clause
// Operator-readable logs, journald-friendly: one line per event on stderr, prefixed with
// the syslog priority as "<N>" (systemd's SyslogLevelPrefix, on by default, turns it into
// the journal's PRIORITY). Formatting happens in a stack buffer: logging never allocates,
// so the daemon may log from its loop. Lines longer than 255 bytes are cut.
#pragma once

#include <cstdint>

namespace sqpose::app {

enum class Level : std::uint8_t { error = 3, warning = 4, notice = 5, info = 6, debug = 7 };

class Log {
 public:
  using Sink = void (*)(void* user, Level level, const char* line);
  /// Writes to stderr (fd 2) with the "<N>" prefix.
  Log() noexcept = default;
  /// Sends lines to `sink` instead (tests, the simulated board's quiet mode).
  Log(Sink sink, void* user) noexcept : sink_(sink), user_(user) {}

  void set_max_level(Level l) noexcept { max_ = l; }
  [[gnu::format(printf, 3, 4)]] void write(Level level, const char* fmt, ...) const noexcept;

  std::uint64_t lines() const noexcept { return lines_; }

 private:
  Sink sink_ = nullptr;
  void* user_ = nullptr;
  Level max_ = Level::info;
  mutable std::uint64_t lines_ = 0;
};

}  // namespace sqpose::app
