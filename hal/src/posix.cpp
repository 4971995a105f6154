// SPDX-License-Identifier: BSD-3-Clause
#include "sqpose/hal/clock.hpp"

#include <time.h>

#include "sqpose/hal/camera_source.hpp"

namespace sqpose::hal {

MonoNs SteadyClock::now_ns() const noexcept {
  timespec ts{};
  clock_gettime(CLOCK_MONOTONIC, &ts);
  return static_cast<MonoNs>(ts.tv_sec) * 1'000'000'000 + ts.tv_nsec;
}

void SteadyClock::sleep_ns(MonoNs d) const noexcept {
  if (d <= 0) return;
  timespec ts{static_cast<time_t>(d / 1'000'000'000), static_cast<long>(d % 1'000'000'000)};
  while (clock_nanosleep(CLOCK_MONOTONIC, 0, &ts, &ts) != 0) {
  }
}

const SteadyClock& SteadyClock::instance() noexcept {
  static const SteadyClock clock;
  return clock;
}

const char* to_string(PixelFormat f) noexcept {
  switch (f) {
    case PixelFormat::yuyv: return "YUYV";
    case PixelFormat::grey: return "GREY";
  }
  return "unknown";
}

}  // namespace sqpose::hal

#include <unistd.h>

#include "sqpose/hal/unique_fd.hpp"

void sqpose::hal::UniqueFd::reset(int fd) noexcept {
  if (fd_ >= 0 && fd_ != fd) {
    if (closer_) {
      (void)closer_->close(fd_);
    } else {
      ::close(fd_);
    }
  }
  fd_ = fd;
}
