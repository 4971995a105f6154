// SPDX-License-Identifier: BSD-3-Clause
#include "sqpose/hal/mock_can_bus.hpp"

#include "sqpose/hal/can_error.hpp"

namespace sqpose::hal {

MockCanBus::MockCanBus() noexcept {
  a_.peer_ = &b_;
  b_.peer_ = &a_;
}

void MockCanBus::unplug() noexcept {
  a_.state_ = LinkState::down;
  b_.state_ = LinkState::down;
}

void MockCanBus::End::inject(const RawCanFrame& raw) noexcept {
  if (state_ == LinkState::down) return;
  if (count_ == queue_.size()) {
    ++stats_.rx_overflow;  // the receive queue is full: the newest frame is lost
    return;
  }
  queue_[(head_ + count_) % queue_.size()] = raw;
  ++count_;
}

bool MockCanBus::End::passes_filters(std::uint16_t id) const noexcept {
  if (!filters_set_) return true;
  for (std::size_t i = 0; i < filter_count_; ++i) {
    if (filters_[i].matches(id)) return true;
  }
  return false;
}

Status MockCanBus::End::set_filters(std::span<const CanFilter> filters) {
  if (filters.size() > filters_.size()) {
    return Status(Errc::capacity_exceeded, "too many CAN filters");
  }
  for (std::size_t i = 0; i < filters.size(); ++i) filters_[i] = filters[i];
  filter_count_ = filters.size();
  filters_set_ = true;
  return Status();
}

Status MockCanBus::End::send(const CanFrame& frame, int /*timeout_ms*/) {
  if (!frame.valid()) return Status(Errc::invalid_argument, "not a CAN 2.0A frame");
  if (state_ == LinkState::down) return Status(Errc::no_device, "CAN link gone");
  if (fail_next_ != Errc::ok) {
    const Errc c = fail_next_;
    fail_next_ = Errc::ok;
    return Status(c, "scripted send failure");
  }
  if (state_ == LinkState::bus_off) {
    // The controller is off the bus until restarted: nothing goes out, and the queue in
    // front of it fills (SocketCAN: ENOBUFS). Nothing is kept to go out after the restart.
    ++stats_.tx_queue_full;
    return Status(Errc::busy, "CAN controller is bus-off");
  }
  if (tx_full_) {
    // Waiting cannot help on simulated time: nothing drains the queue meanwhile.
    ++stats_.tx_queue_full;
    return Status(Errc::busy, "CAN TX queue full");
  }
  RawCanFrame raw;
  raw.can_id = frame.id;
  raw.len = frame.dlc;
  raw.data = frame.data;
  peer_->inject(raw);
  ++stats_.tx_frames;
  return Status();
}

Result<CanFrame> MockCanBus::End::receive(int /*timeout_ms*/) {
  if (state_ == LinkState::down) return unexpected(Errc::no_device, "CAN link gone");
  while (count_ > 0) {
    const RawCanFrame raw = queue_[head_];
    head_ = (head_ + 1) % queue_.size();
    --count_;
    if (raw.can_id & RawCanFrame::kErrFlag) {
      ++stats_.error_frames;
      const auto effect = can_error::apply(state_, raw.can_id & 0x1FFFFFFFU, raw.data);
      state_ = effect.state;
      stats_.bus_off_events += effect.entered_bus_off;
      stats_.no_ack += effect.no_ack;
      continue;
    }
    if ((raw.can_id & (RawCanFrame::kEffFlag | RawCanFrame::kRtrFlag)) ||
        (raw.can_id & 0x1FFFFFFFU) > kCanMaxStdId || raw.len > kCanMaxDlc) {
      ++stats_.rx_rejected;
      continue;
    }
    const auto id = static_cast<std::uint16_t>(raw.can_id & kCanMaxStdId);
    if (!passes_filters(id)) {
      ++stats_.rx_filtered;
      continue;
    }
    CanFrame f;
    f.id = id;
    f.dlc = raw.len;
    for (std::uint8_t i = 0; i < f.dlc; ++i) f.data[i] = raw.data[i];
    ++stats_.rx_frames;
    return f;
  }
  return unexpected(Errc::timeout, "no CAN frame queued");
}

}  // namespace sqpose::hal
