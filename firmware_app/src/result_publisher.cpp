// SPDX-License-Identifier: BSD-3-Clause
// The daemon's transmit side: see result_publisher.hpp.
#include "sqpose/app/result_publisher.hpp"

#include "sqpose/app/daemon.hpp"

namespace sqpose::app {

using protocol::Offset;

ResultPublisher::ResultPublisher(hal::CanLink& link, protocol::MessageIds ids, const Log& log,
                                 DaemonStats& stats) noexcept
    : link_(link), ids_(ids), log_(log), stats_(stats) {}

bool ResultPublisher::send_status(const protocol::StatusMsg& m) {
  const Status s = transmit(protocol::encode(ids_, m, tx_.peek(Offset::status)), Offset::status);
  if (s.ok()) {
    ++stats_.status_sent;
    return true;
  }
  if (count_refusal(s)) log_.write(Level::warning, "CAN: status send failed: %s", s.detail());
  return false;
}

bool ResultPublisher::send_result(const protocol::ObjectResult& r) {
  tag_ = protocol::next_result_tag(tag_);
  constexpr Offset kParts[4] = {Offset::position, Offset::orientation, Offset::size, Offset::shape};
  const std::uint8_t counters[4] = {tx_.peek(kParts[0]), tx_.peek(kParts[1]), tx_.peek(kParts[2]),
                                    tx_.peek(kParts[3])};
  const std::array<CanFrame, 4> frames = protocol::encode_result(ids_, r, tag_, counters);
  for (std::size_t i = 0; i < frames.size(); ++i) {
    const Status s = transmit(frames[i], kParts[i]);
    if (!s.ok()) {
      if (count_refusal(s)) log_.write(Level::warning, "CAN: send 0x%03X failed: %s", frames[i].id, s.detail());
      return false;
    }
  }
  return true;
}

Status ResultPublisher::transmit(const CanFrame& f, Offset o) {
  const Status s = link_.send(f, 0);
  if (s.ok()) tx_.advance(o);
  return s;
}

bool ResultPublisher::count_refusal(const Status& s) noexcept {
  return stats_.tx_errors++ == 0 || s.code() != Errc::busy;
}

}  // namespace sqpose::app
