// SPDX-License-Identifier: BSD-3-Clause
// CanLink over a Linux SocketCAN raw socket: bound to a named interface, kernel receive
// filters (11-bit data frames only), error frames subscribed and turned into a LinkState,
// the kernel's receive-queue drop counter (SO_RXQ_OVFL), non-blocking I/O with poll() and
// CLOCK_MONOTONIC deadlines, and ENOBUFS (full TX queue) retried until the deadline.
//
// The same code runs over any descriptor that carries one struct can_frame per message
// (adopt()): the host tests use an AF_UNIX SOCK_SEQPACKET socketpair, which any kernel has
// (one without the can modules has no AF_CAN; the VM system tests use vcan). Filters are then applied in user space only; the kernel path
// (CAN_RAW_FILTER) is applied as well on a real CAN socket.
// Allocation: none after open(). Thread-safety: one thread.
#pragma once

#include <array>
#include <cstdint>
#include <optional>
#include <string_view>

#include "sqpose/hal/can_link.hpp"
#include "sqpose/hal/capacity.hpp"
#include "sqpose/hal/clock.hpp"
#include "sqpose/hal/unique_fd.hpp"

struct msghdr;

namespace sqpose::hal {

class SocketCanLink final : public CanLink {
 public:
  explicit SocketCanLink(const Clock& clock = SteadyClock::instance()) noexcept
      : clock_(clock) {}

  /// Opens a raw CAN socket on `ifname` (e.g. "can0").
  /// \return ok; Errc::invalid_argument (name too long); Errc::unavailable (the kernel has
  ///         no AF_CAN); Errc::not_found (no such interface); Errc::io (sys_errno set).
  Status open(std::string_view ifname);

  /// Takes a connected descriptor carrying struct can_frame messages (a socketpair, a
  /// test harness). Kernel filters are not available on it; user-space filters apply.
  Status adopt(UniqueFd fd);

  void close() noexcept;
  bool is_open() const noexcept { return fd_.valid(); }
  int fd() const noexcept { return fd_.get(); }  ///< For an outer poll/epoll loop.

  Status send(const CanFrame& frame, int timeout_ms) override;
  Result<CanFrame> receive(int timeout_ms) override;
  Status set_filters(std::span<const CanFilter> filters) override;
  LinkState state() const noexcept override { return state_; }
  CanStats stats() const noexcept override { return stats_; }

  /// The SO_RXQ_OVFL counter carried by a received message's control data, if present.
  /// Public for tests: a socketpair cannot carry this control message.
  static std::optional<std::uint32_t> rx_drop_counter(const msghdr& msg) noexcept;
  /// Folds a cumulative kernel drop counter into stats (handles wrap-around).
  void note_drop_counter(std::uint32_t counter) noexcept;

 private:
  Status apply_kernel_filters() noexcept;
  bool passes_filters(std::uint16_t id) const noexcept;
  Status link_lost(int err) noexcept;

  const Clock& clock_;
  UniqueFd fd_;
  bool kernel_socket_ = false;
  LinkState state_ = LinkState::down;
  CanStats stats_{};
  std::array<CanFilter, capacity::kMaxCanFilters> filters_{};
  std::size_t filter_count_ = 0;
  bool filters_set_ = false;  // set_filters() called: an empty list then means "nothing"
  std::uint32_t last_drop_counter_ = 0;
};

}  // namespace sqpose::hal
