// SPDX-License-Identifier: BSD-3-Clause
#include "usb.hpp"

namespace sqpose::hal::usb {

Error error(int code, const char* detail) noexcept {
  Errc c = Errc::io;
  switch (code) {
    case LIBUSB_ERROR_NO_DEVICE: c = Errc::no_device; break;
    case LIBUSB_ERROR_NOT_FOUND: c = Errc::not_found; break;
    case LIBUSB_ERROR_BUSY: c = Errc::busy; break;
    case LIBUSB_ERROR_TIMEOUT: c = Errc::timeout; break;
    case LIBUSB_ERROR_ACCESS: c = Errc::unavailable; break;
    default: break;
  }
  return Error{c, code, detail};
}

Result<Context> make_context() noexcept {
  libusb_context* ctx = nullptr;
  const int r = libusb_init(&ctx);
  if (r != 0) return unexpected(error(r, "libusb_init failed"));
  return Context(ctx);
}

Result<DeviceList> DeviceList::get(libusb_context* ctx) noexcept {
  libusb_device** devices = nullptr;
  const ssize_t count = libusb_get_device_list(ctx, &devices);
  if (count < 0) return unexpected(error(static_cast<int>(count), "cannot list USB devices"));
  return DeviceList(devices, static_cast<std::size_t>(count));
}

}  // namespace sqpose::hal::usb
