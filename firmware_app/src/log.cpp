// SPDX-License-Identifier: BSD-3-Clause
#include "sqpose/app/log.hpp"

#include <unistd.h>

#include <cstdarg>
#include <cstdio>
#include <cstring>

namespace sqpose::app {

void Log::write(Level level, const char* fmt, ...) const noexcept {
  if (static_cast<int>(level) > static_cast<int>(max_)) return;
  char line[256];
  int n = std::snprintf(line, sizeof line, "<%d>", static_cast<int>(level));
  va_list ap;
  va_start(ap, fmt);
  const int m = std::vsnprintf(line + n, sizeof line - static_cast<std::size_t>(n), fmt, ap);
  va_end(ap);
  ++lines_;
  if (sink_) {
    sink_(user_, level, line + n);
    return;
  }
  std::size_t len = m < 0 ? static_cast<std::size_t>(n) : std::strlen(line);
  if (len > sizeof line - 2) len = sizeof line - 2;
  line[len] = '\n';
  ssize_t w = ::write(2, line, len + 1);
  (void)w;
}

}  // namespace sqpose::app
