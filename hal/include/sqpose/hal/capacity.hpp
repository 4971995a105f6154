// SPDX-License-Identifier: BSD-3-Clause
// Every capacity of hal/ in one place (core/'s are in sqpose/core/capacity.hpp). Backends
// allocate their buffers from these once, in open()/start(); nothing allocates per frame.
#pragma once

#include <cstddef>
#include <cstdint>

namespace sqpose::hal::capacity {

/// Kinect v1 depth frame: 640 x 480 pixels.
inline constexpr std::uint32_t kDepthWidth = 640;
inline constexpr std::uint32_t kDepthHeight = 480;
inline constexpr std::size_t kDepthPixels = std::size_t{kDepthWidth} * kDepthHeight;

/// Frame slots in a depth source's ring: one being filled, one held by the consumer, one
/// ready. When the consumer is slow the oldest ready frame is overwritten (and counted).
inline constexpr std::size_t kDepthRingSlots = 3;

/// V4L2 mmap buffers requested (the driver may grant fewer; at least 2 are required).
inline constexpr std::uint32_t kCameraBuffers = 4;

/// V4L2 buffers a consumer may still hold from earlier streams (frames kept across a
/// stop() or an unplug stay mapped until released). A stream starts only while
/// kCameraBuffers of these are free, so a teardown always finds room for every held one.
inline constexpr std::uint32_t kCameraOrphans = 2 * kCameraBuffers;

/// Received CAN frames an in-memory mock bus end holds before it drops (like a socket's
/// receive queue overflowing).
inline constexpr std::size_t kMockCanQueue = 64;

/// Receive filters one CAN link holds.
inline constexpr std::size_t kMaxCanFilters = 8;

/// GPIO lines one board description names.
inline constexpr std::size_t kMaxGpioLines = 16;

/// Scripted GPIO edges a mock holds.
inline constexpr std::size_t kMockGpioEvents = 64;

}  // namespace sqpose::hal::capacity
