// SPDX-License-Identifier: BSD-3-Clause
// The daemon's transmit side: PM_Status frames and the four data frames of a result,
// encoded by the protocol codec, each with its message's alive counter. A counter counts
// transmissions (docs/can-protocol.md), so a frame the link refuses does not use one. The
// commit of a result is a PM_Status with its tag, sent by the daemon once all four data
// frames went out. No allocation.
#pragma once

#include <cstdint>

#include "sqpose/app/log.hpp"
#include "sqpose/core/protocol/arm_protocol.hpp"
#include "sqpose/hal/can_link.hpp"

namespace sqpose::app {

struct DaemonStats;

class ResultPublisher {
 public:
  /// `stats` gets tx_errors and status_sent.
  ResultPublisher(hal::CanLink& link, protocol::MessageIds ids, const Log& log, DaemonStats& stats) noexcept;
  ResultPublisher(const ResultPublisher&) = delete;
  ResultPublisher& operator=(const ResultPublisher&) = delete;

  /// One PM_Status. \return true when the link took it.
  bool send_status(const protocol::StatusMsg& m);
  /// The four data frames of `r` under the next result tag (tag()). The first frame the
  /// link refuses ends it: without all four there is no result, the rest would be noise.
  /// \return true when all four went out.
  bool send_result(const protocol::ObjectResult& r);
  /// The tag of the last result sent (0: none yet).
  std::uint8_t tag() const noexcept { return tag_; }

 private:
  /// Sends `f`, a frame of message `o`; its counter is used only when the link took it.
  Status transmit(const CanFrame& f, protocol::Offset o);
  /// Counts a refused frame. \return true when it is worth a log line: the first refusal,
  /// and every one but a full TX queue.
  bool count_refusal(const Status& s) noexcept;

  hal::CanLink& link_;
  protocol::MessageIds ids_;
  const Log& log_;
  DaemonStats& stats_;
  protocol::TxCounters tx_;
  std::uint8_t tag_ = 0;
};

}  // namespace sqpose::app
