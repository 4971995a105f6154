// SPDX-License-Identifier: BSD-3-Clause
// Finding Kinect v1 cameras on the bus: the one to open (by serial when several are
// attached), taking it over from the kernel's gspca_kinect, and the list of all of them.
// Private to hal/depth/kinect.
#pragma once

#include <cstddef>
#include <span>

#include "sqpose/hal/kinect_depth_source.hpp"
#include "sqpose/hal/kinect_protocol.hpp"
#include "usb.hpp"

namespace sqpose::hal::kinect {

struct FoundCamera {
  usb::Handle handle;
  int iso_packet_size = kIsoPacketSize;  ///< The depth endpoint's, as the device reports it.
};

/// Opens the first model-1414 camera (045e:02ae) with `serial`, or the first one at all
/// when serial is nullptr.
/// \return the camera; Errc::no_device (none with that serial), Errc::unavailable (only
///         cameras that are not a 1414, or no permission), or the libusb error of the
///         last camera that would not open.
Result<FoundCamera> find_camera(libusb_context* ctx, const char* serial) noexcept;

/// Detaches the kernel's driver and claims interface 0.
/// \return the claimed camera, or the libusb error (Errc::busy: another program has it).
Result<usb::ClaimedInterface> claim_camera(usb::Handle handle) noexcept;

/// Writes the attached cameras (any model) into `out`. \return how many.
Result<std::size_t> list_cameras(libusb_context* ctx, std::span<KinectInfo> out) noexcept;

}  // namespace sqpose::hal::kinect
