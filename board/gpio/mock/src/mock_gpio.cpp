// SPDX-License-Identifier: BSD-3-Clause
#include "sqpose/board/mock_gpio.hpp"

namespace sqpose::board {

Status MockGpio::open(const BoardDescription& board) {
  const Status v = validate(board);
  if (!v.ok()) return v;
  board_ = &board;
  for (std::size_t i = 0; i < board.lines.size(); ++i) {
    level_[i] = board.lines[i].direction == LineDirection::output && board.lines[i].initial_active;
    writes_[i] = 0;
    last_edge_ns_[i] = INT64_MIN / 2;
  }
  head_ = count_ = 0;
  return Status();
}

Result<hal::GpioLine> MockGpio::line(std::string_view name) const {
  if (!board_) return unexpected(Errc::unavailable, "GPIO not open");
  const int i = find_line(*board_, name);
  if (i < 0) return unexpected(Errc::not_found, "no GPIO line by that name on this board");
  return static_cast<hal::GpioLine>(i);
}

Status MockGpio::schedule(std::string_view name, bool active, hal::MonoNs at_ns) {
  if (!board_) return Status(Errc::unavailable, "GPIO not open");
  const int i = find_line(*board_, name);
  if (i < 0 || board_->lines[static_cast<std::size_t>(i)].direction != LineDirection::input) {
    return Status(Errc::invalid_argument, "not an input line of this board");
  }
  if (count_ == script_.size()) return Status(Errc::capacity_exceeded, "GPIO script full");
  script_[(head_ + count_) % script_.size()] = {static_cast<hal::GpioLine>(i), active, at_ns};
  ++count_;
  return Status();
}

int MockGpio::driven(std::string_view name) const noexcept {
  if (!board_) return -1;
  const int i = find_line(*board_, name);
  return i < 0 ? -1 : static_cast<int>(level_[static_cast<std::size_t>(i)]);
}

std::uint32_t MockGpio::writes(std::string_view name) const noexcept {
  if (!board_) return 0;
  const int i = find_line(*board_, name);
  return i < 0 ? 0 : writes_[static_cast<std::size_t>(i)];
}

Status MockGpio::set(hal::GpioLine line, bool active) {
  if (!board_ || line >= board_->lines.size()) return Status(Errc::invalid_argument, "unknown GPIO line");
  if (board_->lines[line].direction != LineDirection::output) {
    return Status(Errc::invalid_argument, "GPIO line is an input");
  }
  level_[line] = active;
  ++writes_[line];
  return Status();
}

Result<bool> MockGpio::get(hal::GpioLine line) {
  if (!board_ || line >= board_->lines.size()) return unexpected(Errc::invalid_argument, "unknown GPIO line");
  return bool{level_[line]};
}

Result<hal::GpioEvent> MockGpio::wait_event(int timeout_ms) {
  if (!board_) return unexpected(Errc::unavailable, "GPIO not open");
  const hal::MonoNs deadline = clock_.now_ns() + hal::MonoNs{timeout_ms < 0 ? 0 : timeout_ms} * hal::kNsPerMs;
  while (count_ > 0) {
    const Change c = script_[head_];
    if (c.at_ns > deadline) break;
    head_ = (head_ + 1) % script_.size();
    --count_;
    if (c.at_ns > clock_.now_ns()) clock_.sleep_ns(c.at_ns - clock_.now_ns());
    if (level_[c.line] == c.active) continue;  // no change, no edge
    level_[c.line] = c.active;
    const LineSpec& spec = board_->lines[c.line];
    const hal::Edge edge = c.active ? hal::Edge::rising : hal::Edge::falling;
    const bool wanted = spec.edges == EdgeDetect::both ||
                        (spec.edges == EdgeDetect::rising && edge == hal::Edge::rising) ||
                        (spec.edges == EdgeDetect::falling && edge == hal::Edge::falling);
    if (!wanted) continue;
    if (c.at_ns - last_edge_ns_[c.line] < hal::MonoNs{spec.debounce_ms} * hal::kNsPerMs) {
      ++debounced_;
      continue;
    }
    last_edge_ns_[c.line] = c.at_ns;
    hal::GpioEvent e;
    e.line = c.line;
    e.edge = edge;
    e.active = c.active;
    e.timestamp_ns = c.at_ns;
    return e;
  }
  const hal::MonoNs left = deadline - clock_.now_ns();
  if (left > 0) clock_.sleep_ns(left);
  return unexpected(Errc::timeout, "no GPIO edge within the timeout");
}

}  // namespace sqpose::board
