// SPDX-License-Identifier: BSD-3-Clause
#include "sqpose/hal/socketcan_link.hpp"

#include <fcntl.h>
#include <linux/can.h>
#include <linux/can/error.h>
#include <linux/can/raw.h>
#include <net/if.h>
#include <poll.h>
#include <sys/socket.h>
#include <unistd.h>

#include <cerrno>
#include <cstring>

#include "sqpose/hal/can_error.hpp"

namespace sqpose::hal {

// The pure error-frame decoder mirrors the kernel's constants; keep them in step.
static_assert(can_error::kTxTimeout == CAN_ERR_TX_TIMEOUT);
static_assert(can_error::kLostArb == CAN_ERR_LOSTARB);
static_assert(can_error::kCrtl == CAN_ERR_CRTL);
static_assert(can_error::kProt == CAN_ERR_PROT);
static_assert(can_error::kTrx == CAN_ERR_TRX);
static_assert(can_error::kAck == CAN_ERR_ACK);
static_assert(can_error::kBusOff == CAN_ERR_BUSOFF);
static_assert(can_error::kBusError == CAN_ERR_BUSERROR);
static_assert(can_error::kRestarted == CAN_ERR_RESTARTED);
static_assert(can_error::kCnt == CAN_ERR_CNT);
static_assert(can_error::kCrtlRxOverflow == CAN_ERR_CRTL_RX_OVERFLOW);
static_assert(can_error::kCrtlTxOverflow == CAN_ERR_CRTL_TX_OVERFLOW);
static_assert(can_error::kCrtlRxWarning == CAN_ERR_CRTL_RX_WARNING);
static_assert(can_error::kCrtlTxWarning == CAN_ERR_CRTL_TX_WARNING);
static_assert(can_error::kCrtlRxPassive == CAN_ERR_CRTL_RX_PASSIVE);
static_assert(can_error::kCrtlTxPassive == CAN_ERR_CRTL_TX_PASSIVE);
static_assert(can_error::kCrtlActive == CAN_ERR_CRTL_ACTIVE);
static_assert(sizeof(can_frame) == CAN_MTU);

namespace {

Error sys_error(Errc c, int err, const char* detail) noexcept { return Error{c, err, detail}; }

}  // namespace

Status SocketCanLink::open(std::string_view ifname) {
  close();
  if (ifname.empty() || ifname.size() >= IFNAMSIZ) {
    return Status(Errc::invalid_argument, "CAN interface name empty or too long");
  }
  char name[IFNAMSIZ] = {};
  std::memcpy(name, ifname.data(), ifname.size());

  UniqueFd fd(::socket(PF_CAN, SOCK_RAW | SOCK_NONBLOCK | SOCK_CLOEXEC, CAN_RAW));
  if (!fd.valid()) {
    const int err = errno;
    if (err == EAFNOSUPPORT || err == EPROTONOSUPPORT) {
      return sys_error(Errc::unavailable, err, "kernel has no SocketCAN (AF_CAN)");
    }
    return sys_error(Errc::io, err, "socket(PF_CAN) failed");
  }
  const unsigned index = ::if_nametoindex(name);
  if (index == 0) return sys_error(Errc::not_found, errno, "no such CAN interface");

  const can_err_mask_t err_mask = can_error::kSubscribed;
  if (::setsockopt(fd.get(), SOL_CAN_RAW, CAN_RAW_ERR_FILTER, &err_mask, sizeof err_mask) != 0) {
    return sys_error(Errc::io, errno, "CAN_RAW_ERR_FILTER failed");
  }
  const int one = 1;
  if (::setsockopt(fd.get(), SOL_SOCKET, SO_RXQ_OVFL, &one, sizeof one) != 0) {
    return sys_error(Errc::io, errno, "SO_RXQ_OVFL failed");
  }
  sockaddr_can addr{};
  addr.can_family = AF_CAN;
  addr.can_ifindex = static_cast<int>(index);
  if (::bind(fd.get(), reinterpret_cast<const sockaddr*>(&addr), sizeof addr) != 0) {
    return sys_error(Errc::io, errno, "bind to CAN interface failed");
  }
  fd_ = std::move(fd);
  kernel_socket_ = true;
  state_ = LinkState::error_active;
  last_drop_counter_ = 0;
  return apply_kernel_filters();
}

Status SocketCanLink::adopt(UniqueFd fd) {
  close();
  if (!fd.valid()) return Status(Errc::invalid_argument, "invalid descriptor");
  const int flags = ::fcntl(fd.get(), F_GETFL);
  if (flags < 0 || ::fcntl(fd.get(), F_SETFL, flags | O_NONBLOCK) != 0) {
    return sys_error(Errc::io, errno, "cannot make descriptor non-blocking");
  }
  fd_ = std::move(fd);
  kernel_socket_ = false;
  state_ = LinkState::error_active;
  last_drop_counter_ = 0;
  return Status();
}

void SocketCanLink::close() noexcept {
  fd_.reset();
  state_ = LinkState::down;
}

Status SocketCanLink::set_filters(std::span<const CanFilter> filters) {
  if (filters.size() > filters_.size()) {
    return Status(Errc::capacity_exceeded, "too many CAN filters");
  }
  for (std::size_t i = 0; i < filters.size(); ++i) filters_[i] = filters[i];
  filter_count_ = filters.size();
  filters_set_ = true;
  return apply_kernel_filters();
}

Status SocketCanLink::apply_kernel_filters() noexcept {
  if (!kernel_socket_ || !fd_.valid() || !filters_set_) return Status();
  can_filter kf[capacity::kMaxCanFilters];
  for (std::size_t i = 0; i < filter_count_; ++i) {
    // Masking the EFF and RTR flags too makes the kernel pass 11-bit data frames only.
    kf[i].can_id = filters_[i].id & CAN_SFF_MASK;
    kf[i].can_mask = (filters_[i].mask & CAN_SFF_MASK) | CAN_EFF_FLAG | CAN_RTR_FLAG;
  }
  // An empty list (length 0) tells the kernel to deliver no data frames at all.
  if (::setsockopt(fd_.get(), SOL_CAN_RAW, CAN_RAW_FILTER, filter_count_ ? kf : nullptr,
                   static_cast<socklen_t>(filter_count_ * sizeof(can_filter))) != 0) {
    return sys_error(Errc::io, errno, "CAN_RAW_FILTER failed");
  }
  return Status();
}

bool SocketCanLink::passes_filters(std::uint16_t id) const noexcept {
  if (!filters_set_) return true;
  for (std::size_t i = 0; i < filter_count_; ++i) {
    if (filters_[i].matches(id)) return true;
  }
  return false;
}

Status SocketCanLink::link_lost(int err) noexcept {
  state_ = LinkState::down;
  return sys_error(Errc::no_device, err, "CAN link gone");
}

std::optional<std::uint32_t> SocketCanLink::rx_drop_counter(const msghdr& msg) noexcept {
  for (cmsghdr* c = CMSG_FIRSTHDR(const_cast<msghdr*>(&msg)); c != nullptr;
       c = CMSG_NXTHDR(const_cast<msghdr*>(&msg), c)) {
    if (c->cmsg_level == SOL_SOCKET && c->cmsg_type == SO_RXQ_OVFL &&
        c->cmsg_len >= CMSG_LEN(sizeof(std::uint32_t))) {
      std::uint32_t v = 0;
      std::memcpy(&v, CMSG_DATA(c), sizeof v);
      return v;
    }
  }
  return std::nullopt;
}

void SocketCanLink::note_drop_counter(std::uint32_t counter) noexcept {
  // The kernel's counter is cumulative per socket and wraps at 2^32.
  stats_.rx_overflow += static_cast<std::uint32_t>(counter - last_drop_counter_);
  last_drop_counter_ = counter;
}

Result<CanFrame> SocketCanLink::receive(int timeout_ms) {
  if (!fd_.valid() || state_ == LinkState::down) {
    return unexpected(Error{Errc::no_device, 0, "CAN link not open"});
  }
  const MonoNs deadline = clock_.now_ns() + MonoNs{timeout_ms < 0 ? 0 : timeout_ms} * kNsPerMs;
  for (;;) {
    can_frame cf{};
    iovec iov{&cf, sizeof cf};
    alignas(cmsghdr) unsigned char control[CMSG_SPACE(sizeof(std::uint32_t)) * 2];
    msghdr msg{};
    msg.msg_iov = &iov;
    msg.msg_iovlen = 1;
    msg.msg_control = control;
    msg.msg_controllen = sizeof control;
    const ssize_t n = ::recvmsg(fd_.get(), &msg, MSG_DONTWAIT);
    if (n < 0) {
      const int err = errno;
      if (err == EINTR) continue;
      if (err == EAGAIN || err == EWOULDBLOCK) {
        const int wait = remaining_ms(clock_, deadline);
        if (wait == 0) return unexpected(Errc::timeout, "no CAN frame within the timeout");
        pollfd p{fd_.get(), POLLIN, 0};
        if (::poll(&p, 1, wait) < 0 && errno != EINTR) {
          return unexpected(sys_error(Errc::io, errno, "poll on CAN socket failed"));
        }
        continue;  // readable, hung up or timed out: recvmsg tells which
      }
      if (err == ENETDOWN) {
        return unexpected(sys_error(Errc::unavailable, err, "CAN interface is down"));
      }
      if (err == ENODEV || err == ENXIO || err == EBADF || err == ECONNRESET) {
        return unexpected(link_lost(err).error());
      }
      return unexpected(sys_error(Errc::io, err, "recvmsg on CAN socket failed"));
    }
    if (n == 0) return unexpected(link_lost(0).error());  // the peer closed (socketpair)

    if (auto counter = rx_drop_counter(msg)) note_drop_counter(*counter);

    if (static_cast<std::size_t>(n) != sizeof cf || (msg.msg_flags & MSG_TRUNC)) {
      ++stats_.rx_rejected;  // short read, or a CAN FD frame we never asked for
      continue;
    }
    if (cf.can_id & CAN_ERR_FLAG) {
      ++stats_.error_frames;
      std::array<std::uint8_t, 8> data{};
      std::memcpy(data.data(), cf.data, 8);
      const auto effect = can_error::apply(state_, cf.can_id & CAN_ERR_MASK, data);
      state_ = effect.state;
      stats_.bus_off_events += effect.entered_bus_off;
      stats_.no_ack += effect.no_ack;
      continue;
    }
    if ((cf.can_id & (CAN_EFF_FLAG | CAN_RTR_FLAG)) || (cf.can_id & CAN_EFF_MASK) > CAN_SFF_MASK ||
        cf.len > CAN_MAX_DLEN) {
      ++stats_.rx_rejected;
      continue;
    }
    const auto id = static_cast<std::uint16_t>(cf.can_id & CAN_SFF_MASK);
    if (!passes_filters(id)) {
      ++stats_.rx_filtered;
      continue;
    }
    CanFrame f;
    f.id = id;
    f.dlc = cf.len;
    std::memcpy(f.data.data(), cf.data, f.dlc);
    ++stats_.rx_frames;
    return f;
  }
}

Status SocketCanLink::send(const CanFrame& frame, int timeout_ms) {
  if (!frame.valid()) return Status(Errc::invalid_argument, "not a CAN 2.0A frame");
  if (!fd_.valid() || state_ == LinkState::down) {
    return Status(Errc::no_device, "CAN link not open");
  }
  can_frame cf{};
  cf.can_id = frame.id;
  cf.len = frame.dlc;
  std::memcpy(cf.data, frame.data.data(), frame.dlc);

  const MonoNs deadline = clock_.now_ns() + MonoNs{timeout_ms < 0 ? 0 : timeout_ms} * kNsPerMs;
  for (;;) {
    const ssize_t n = ::send(fd_.get(), &cf, sizeof cf, MSG_DONTWAIT | MSG_NOSIGNAL);
    if (n == static_cast<ssize_t>(sizeof cf)) {
      ++stats_.tx_frames;
      return Status();
    }
    const int err = n < 0 ? errno : EIO;
    if (err == EINTR) continue;
    if (err == ENOBUFS || err == EAGAIN || err == EWOULDBLOCK) {
      // A full CAN TX queue gives ENOBUFS, and POLLOUT does not reliably say when it
      // drains (can-utils cangen): wait in short slices and retry until the deadline.
      const int wait = remaining_ms(clock_, deadline);
      if (wait == 0) {
        ++stats_.tx_queue_full;
        return sys_error(Errc::busy, err, "CAN TX queue full");
      }
      pollfd p{fd_.get(), POLLOUT, 0};
      (void)::poll(&p, 1, wait < 5 ? wait : 5);
      continue;
    }
    if (err == ENETDOWN) return sys_error(Errc::unavailable, err, "CAN interface is down");
    if (err == EPIPE || err == ECONNRESET || err == ENODEV || err == ENXIO || err == ENOTCONN) {
      return link_lost(err);
    }
    return sys_error(Errc::io, err, "send on CAN socket failed");
  }
}

}  // namespace sqpose::hal
