// SPDX-License-Identifier: BSD-3-Clause
#include "sqpose/board/board_description.hpp"

#include <cstring>

#include "sqpose/hal/capacity.hpp"

namespace sqpose::board {

namespace {
constexpr LineSpec kReferenceLines[] = {
    {"SQ_STATUS_LED", LineDirection::output, false, Bias::as_is, false, EdgeDetect::none, 0},
    {"SQ_SENSOR_PWR_EN", LineDirection::output, false, Bias::as_is, true, EdgeDetect::none, 0},
    {"SQ_ESTOP", LineDirection::input, false, Bias::pull_up, false, EdgeDetect::both, 20},
    {"SQ_CAPTURE_TRIG", LineDirection::input, false, Bias::pull_down, false, EdgeDetect::rising, 0},
};
constexpr BoardDescription kReference{
    "sqpose-reference", "sqpose", kReferenceLines, "can0",
    "/dev/v4l/by-id/usb-camera-video-index0", nullptr};
}  // namespace

const BoardDescription& reference_board() noexcept { return kReference; }

Status validate(const BoardDescription& board) noexcept {
  if (board.lines.size() > hal::capacity::kMaxGpioLines) {
    return Status(Errc::invalid_argument, "board names more GPIO lines than the capacity");
  }
  for (std::size_t i = 0; i < board.lines.size(); ++i) {
    const LineSpec& l = board.lines[i];
    if (l.name == nullptr || l.name[0] == '\0') return Status(Errc::invalid_argument, "GPIO line without a name");
    for (std::size_t j = 0; j < i; ++j) {
      if (std::strcmp(board.lines[j].name, l.name) == 0) {
        return Status(Errc::invalid_argument, "GPIO line named twice");
      }
    }
    if (l.direction == LineDirection::output && (l.edges != EdgeDetect::none || l.debounce_ms != 0)) {
      return Status(Errc::invalid_argument, "edges or debounce asked of an output");
    }
  }
  return Status();
}

int find_line(const BoardDescription& board, std::string_view name) noexcept {
  for (std::size_t i = 0; i < board.lines.size(); ++i) {
    if (name == board.lines[i].name) return static_cast<int>(i);
  }
  return -1;
}

}  // namespace sqpose::board
