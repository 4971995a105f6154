// SPDX-License-Identifier: BSD-3-Clause
#include "sqpose/board/gpiod_gpio.hpp"

#include <gpiod.h>
#include <poll.h>

#include <cerrno>

namespace sqpose::board {

namespace {

int request_type(const LineSpec& l) noexcept {
  if (l.direction == LineDirection::output) return GPIOD_LINE_REQUEST_DIRECTION_OUTPUT;
  switch (l.edges) {
    case EdgeDetect::none: return GPIOD_LINE_REQUEST_DIRECTION_INPUT;
    case EdgeDetect::rising: return GPIOD_LINE_REQUEST_EVENT_RISING_EDGE;
    case EdgeDetect::falling: return GPIOD_LINE_REQUEST_EVENT_FALLING_EDGE;
    case EdgeDetect::both: return GPIOD_LINE_REQUEST_EVENT_BOTH_EDGES;
  }
  return GPIOD_LINE_REQUEST_DIRECTION_INPUT;
}

int request_flags(const LineSpec& l) noexcept {
  int f = l.active_low ? GPIOD_LINE_REQUEST_FLAG_ACTIVE_LOW : 0;
  switch (l.bias) {
    case Bias::as_is: break;
    case Bias::pull_up: f |= GPIOD_LINE_REQUEST_FLAG_BIAS_PULL_UP; break;
    case Bias::pull_down: f |= GPIOD_LINE_REQUEST_FLAG_BIAS_PULL_DOWN; break;
    case Bias::disabled: f |= GPIOD_LINE_REQUEST_FLAG_BIAS_DISABLE; break;
  }
  return f;
}

}  // namespace

GpiodGpio::~GpiodGpio() { close(); }

void GpiodGpio::close() noexcept {
  for (gpiod_line*& l : lines_) {
    if (l) {
      gpiod_line_release(l);
      gpiod_line_close_chip(l);
      l = nullptr;
    }
  }
  board_ = nullptr;
}

Status GpiodGpio::open(const BoardDescription& board) {
  close();
  missing_ = nullptr;
  const Status v = validate(board);
  if (!v.ok()) return v;
  for (std::size_t i = 0; i < board.lines.size(); ++i) {
    const LineSpec& spec = board.lines[i];
    errno = 0;
    gpiod_line* l = gpiod_line_find(spec.name);
    if (!l) {
      const int err = errno;
      close();
      if (err == ENOENT || err == 0) {
        missing_ = spec.name;
        return Status(Error{Errc::not_found, err, "GPIO line name not found"});
      }
      return Status(Error{Errc::io, err, "GPIO line lookup failed"});
    }
    lines_[i] = l;
    gpiod_line_request_config config{board.gpio_consumer, request_type(spec), request_flags(spec)};
    if (gpiod_line_request(l, &config, spec.initial_active ? 1 : 0) != 0) {
      const int err = errno;
      close();
      return Status(Error{err == EBUSY ? Errc::busy : Errc::io, err, "GPIO line request failed"});
    }
    last_edge_ns_[i] = INT64_MIN / 2;
  }
  board_ = &board;
  return Status();
}

Result<hal::GpioLine> GpiodGpio::line(std::string_view name) const {
  if (!board_) return unexpected(Errc::unavailable, "GPIO not open");
  const int i = find_line(*board_, name);
  if (i < 0) return unexpected(Errc::not_found, "no GPIO line by that name on this board");
  return static_cast<hal::GpioLine>(i);
}

Status GpiodGpio::set(hal::GpioLine line, bool active) {
  if (!board_ || line >= board_->lines.size()) return Status(Errc::invalid_argument, "unknown GPIO line");
  if (board_->lines[line].direction != LineDirection::output) {
    return Status(Errc::invalid_argument, "GPIO line is an input");
  }
  if (gpiod_line_set_value(lines_[line], active ? 1 : 0) != 0) {
    return Status(Error{Errc::io, errno, "GPIO set failed"});
  }
  return Status();
}

Result<bool> GpiodGpio::get(hal::GpioLine line) {
  if (!board_ || line >= board_->lines.size()) return unexpected(Errc::invalid_argument, "unknown GPIO line");
  const int v = gpiod_line_get_value(lines_[line]);
  if (v < 0) return unexpected(Error{Errc::io, errno, "GPIO get failed"});
  return v == 1;
}

Result<hal::GpioEvent> GpiodGpio::wait_event(int timeout_ms) {
  if (!board_) return unexpected(Errc::unavailable, "GPIO not open");
  pollfd fds[hal::capacity::kMaxGpioLines];
  hal::GpioLine which[hal::capacity::kMaxGpioLines];
  nfds_t n = 0;
  for (std::size_t i = 0; i < board_->lines.size(); ++i) {
    const LineSpec& s = board_->lines[i];
    if (s.direction != LineDirection::input || s.edges == EdgeDetect::none) continue;
    fds[n] = {gpiod_line_event_get_fd(lines_[i]), POLLIN | POLLPRI, 0};
    which[n] = static_cast<hal::GpioLine>(i);
    ++n;
  }
  if (n == 0) return unexpected(Errc::unavailable, "no GPIO line asks for edges");
  for (;;) {
    const int r = ::poll(fds, n, timeout_ms);
    if (r < 0 && errno == EINTR) continue;
    if (r < 0) return unexpected(Error{Errc::io, errno, "poll on GPIO events failed"});
    if (r == 0) return unexpected(Errc::timeout, "no GPIO edge within the timeout");
    for (nfds_t k = 0; k < n; ++k) {
      if (!(fds[k].revents & (POLLIN | POLLPRI))) continue;
      const hal::GpioLine i = which[k];
      gpiod_line_event ev{};
      if (gpiod_line_event_read(lines_[i], &ev) != 0) {
        return unexpected(Error{Errc::io, errno, "GPIO event read failed"});
      }
      const std::int64_t ns = static_cast<std::int64_t>(ev.ts.tv_sec) * 1'000'000'000 + ev.ts.tv_nsec;
      const std::int64_t min_gap = std::int64_t{board_->lines[i].debounce_ms} * 1'000'000;
      if (ns - last_edge_ns_[i] < min_gap) {
        ++debounced_;  // contact bounce
        continue;
      }
      last_edge_ns_[i] = ns;
      hal::GpioEvent e;
      e.line = i;
      e.edge = ev.event_type == GPIOD_LINE_EVENT_RISING_EDGE ? hal::Edge::rising : hal::Edge::falling;
      e.active = e.edge == hal::Edge::rising;
      e.timestamp_ns = ns;
      return e;
    }
    // Only bounces this round: wait again (the timeout restarts, bounded by the bounce).
  }
}

}  // namespace sqpose::board
