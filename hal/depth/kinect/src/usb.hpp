// SPDX-License-Identifier: BSD-3-Clause
// One owner for each libusb resource the Kinect driver holds: the context, a list of the
// attached devices, an open handle, an open handle with its interface claimed, and a
// transfer. Each frees what it owns when it goes, so every close path is the same one.
// Private to hal/depth/kinect.
#pragma once

#include <libusb.h>

#include <cstddef>
#include <memory>
#include <span>

#include "sqpose/core/status.hpp"

namespace sqpose::hal::usb {

/// A libusb error code as an Error: LIBUSB_ERROR_* mapped to Errc, the code in sys_errno.
Error error(int code, const char* detail) noexcept;

struct ContextDeleter {
  void operator()(libusb_context* c) const noexcept { libusb_exit(c); }
};
using Context = std::unique_ptr<libusb_context, ContextDeleter>;
/// \return a new libusb context, or the error of libusb_init.
Result<Context> make_context() noexcept;

struct HandleDeleter {
  void operator()(libusb_device_handle* h) const noexcept { libusb_close(h); }
};
using Handle = std::unique_ptr<libusb_device_handle, HandleDeleter>;

struct TransferDeleter {
  void operator()(libusb_transfer* t) const noexcept { libusb_free_transfer(t); }
};
/// A transfer libusb does not own (never submitted, or back from its callback): a
/// transfer still in flight is released from its owner (leaked) instead.
using Transfer = std::unique_ptr<libusb_transfer, TransferDeleter>;

/// The devices attached when it was made, their references dropped when it goes.
class DeviceList {
 public:
  /// \return the list, or Errc::io and friends ("cannot list USB devices").
  static Result<DeviceList> get(libusb_context* ctx) noexcept;
  DeviceList(DeviceList&& o) noexcept : devices_(o.devices_), count_(o.count_) {
    o.devices_ = nullptr;
    o.count_ = 0;
  }
  DeviceList& operator=(DeviceList&&) = delete;
  ~DeviceList() {
    if (devices_) libusb_free_device_list(devices_, 1);
  }
  std::span<libusb_device* const> devices() const noexcept { return {devices_, count_}; }

 private:
  DeviceList(libusb_device** devices, std::size_t count) noexcept : devices_(devices), count_(count) {}
  libusb_device** devices_;
  std::size_t count_;
};

/// An open handle with one interface claimed: the interface is released, then the handle
/// closed, when it goes.
class ClaimedInterface {
 public:
  ClaimedInterface(Handle handle, int number) noexcept : handle_(std::move(handle)), number_(number) {}
  ClaimedInterface(ClaimedInterface&&) noexcept = default;
  ClaimedInterface& operator=(ClaimedInterface&&) = delete;
  ~ClaimedInterface() {
    if (handle_) (void)libusb_release_interface(handle_.get(), number_);
  }
  libusb_device_handle* get() const noexcept { return handle_.get(); }

 private:
  Handle handle_;
  int number_;
};

}  // namespace sqpose::hal::usb
