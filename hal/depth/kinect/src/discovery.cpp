// SPDX-License-Identifier: BSD-3-Clause
#include "discovery.hpp"

#include <cstring>
#include <optional>

namespace sqpose::hal::kinect {

namespace {

// The device's descriptor if it is a Kinect v1 camera (of any model).
std::optional<libusb_device_descriptor> camera_descriptor(libusb_device* dev) noexcept {
  libusb_device_descriptor d{};
  if (libusb_get_device_descriptor(dev, &d) != 0) return std::nullopt;
  if (d.idVendor != kVendorMicrosoft || d.idProduct != kProductCamera) return std::nullopt;
  return d;
}

// The serial number string into out (NUL-terminated). \return its length, or < 0.
int read_serial(libusb_device_handle* h, const libusb_device_descriptor& d, char* out, int size) noexcept {
  return libusb_get_string_descriptor_ascii(h, d.iSerialNumber, reinterpret_cast<unsigned char*>(out), size);
}

}  // namespace

Result<FoundCamera> find_camera(libusb_context* ctx, const char* serial) noexcept {
  auto list = usb::DeviceList::get(ctx);
  if (!list) return unexpected(list.error());
  Error why{Errc::no_device, 0, "no Kinect v1 camera (045e:02ae) found"};
  for (libusb_device* dev : list->devices()) {
    const auto d = camera_descriptor(dev);
    if (!d) continue;
    if (d->bcdDevice != kBcdDevice1414) {
      why = Error{Errc::unavailable, 0, "Kinect camera is not a model 1414"};
      continue;
    }
    libusb_device_handle* h = nullptr;
    const int r = libusb_open(dev, &h);
    if (r != 0) {
      why = usb::error(r, "cannot open the Kinect camera");
      continue;
    }
    usb::Handle handle(h);
    if (serial != nullptr) {
      char found[64] = {};
      if (read_serial(h, *d, found, sizeof found) < 0 || std::strcmp(found, serial) != 0) continue;
    }
    const int packet_size = libusb_get_max_iso_packet_size(dev, kEndpointDepth);
    return FoundCamera{std::move(handle), packet_size > 0 ? packet_size : kIsoPacketSize};
  }
  return unexpected(why);
}

Result<usb::ClaimedInterface> claim_camera(usb::Handle handle) noexcept {
  // gspca_kinect binds this camera; take it over (not supported everywhere: ignore).
  (void)libusb_set_auto_detach_kernel_driver(handle.get(), 1);
  const int r = libusb_claim_interface(handle.get(), 0);
  if (r != 0) return unexpected(usb::error(r, "cannot claim the Kinect camera interface"));
  return usb::ClaimedInterface(std::move(handle), 0);
}

Result<std::size_t> list_cameras(libusb_context* ctx, std::span<KinectInfo> out) noexcept {
  auto list = usb::DeviceList::get(ctx);
  if (!list) return unexpected(list.error());
  std::size_t n = 0;
  for (libusb_device* dev : list->devices()) {
    if (n == out.size()) break;
    const auto d = camera_descriptor(dev);
    if (!d) continue;
    KinectInfo& info = out[n++];
    info = KinectInfo{};
    info.bus = libusb_get_bus_number(dev);
    info.address = libusb_get_device_address(dev);
    info.bcd_device = d->bcdDevice;
    libusb_device_handle* h = nullptr;
    if (libusb_open(dev, &h) == 0) {
      const usb::Handle handle(h);
      (void)read_serial(h, *d, info.serial, sizeof info.serial - 1);
    }
  }
  return n;
}

}  // namespace sqpose::hal::kinect
