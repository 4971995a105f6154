// SPDX-License-Identifier: BSD-3-Clause
// An in-memory CAN bus with two ends, each a CanLink: what one end sends the other
// receives, in order, through a fixed receive queue (a full queue drops and counts, like a
// socket's). The test or the simulated board scripts the rest: raw frames as a driver
// would deliver them (29-bit, RTR, DLC > 8, error frames), a full TX queue, failures, an
// unplug. An end in bus_off (after an injected bus-off error frame, until an injected
// restart) sends nothing: send() says Errc::busy. Receiving never sleeps: an empty queue is an immediate Errc::timeout (the
// simulated world has no other thread that could fill it).
// Allocation: none. Thread-safety: one thread.
#pragma once

#include <array>
#include <cstdint>

#include "sqpose/hal/can_link.hpp"
#include "sqpose/hal/capacity.hpp"

namespace sqpose::hal {

/// A frame as SocketCAN delivers it: id with the EFF/RTR/ERR flag bits, raw length.
struct RawCanFrame {
  static constexpr std::uint32_t kEffFlag = 0x80000000U;
  static constexpr std::uint32_t kRtrFlag = 0x40000000U;
  static constexpr std::uint32_t kErrFlag = 0x20000000U;
  std::uint32_t can_id = 0;
  std::uint8_t len = 0;
  std::array<std::uint8_t, 8> data{};
};

class MockCanBus {
 public:
  class End final : public CanLink {
   public:
    Status send(const CanFrame& frame, int timeout_ms) override;
    Result<CanFrame> receive(int timeout_ms) override;
    Status set_filters(std::span<const CanFilter> filters) override;
    LinkState state() const noexcept override { return state_; }
    CanStats stats() const noexcept override { return stats_; }

    /// Delivers a raw frame to this end as a driver would (validated on receive).
    void inject(const RawCanFrame& raw) noexcept;
    /// Makes send() report a full TX queue (Errc::busy) until cleared.
    void set_tx_full(bool full) noexcept { tx_full_ = full; }
    /// The next send() fails with `code` and sends nothing.
    void fail_next_send(Errc code) noexcept { fail_next_ = code; }
    std::size_t queued() const noexcept { return count_; }

   private:
    friend class MockCanBus;
    End() = default;
    bool passes_filters(std::uint16_t id) const noexcept;

    End* peer_ = nullptr;
    LinkState state_ = LinkState::error_active;
    CanStats stats_{};
    std::array<RawCanFrame, capacity::kMockCanQueue> queue_{};
    std::size_t head_ = 0, count_ = 0;
    std::array<CanFilter, capacity::kMaxCanFilters> filters_{};
    std::size_t filter_count_ = 0;
    bool filters_set_ = false;
    bool tx_full_ = false;
    Errc fail_next_ = Errc::ok;
  };

  MockCanBus() noexcept;
  MockCanBus(const MockCanBus&) = delete;
  MockCanBus& operator=(const MockCanBus&) = delete;

  End& a() noexcept { return a_; }
  End& b() noexcept { return b_; }

  /// Both ends go down (the adapter was pulled); they stay down.
  void unplug() noexcept;

 private:
  End a_, b_;
};

}  // namespace sqpose::hal
