// SPDX-License-Identifier: BSD-3-Clause
// Test support: synthesises Kinect v1 depth packet streams (what endpoint 0x82 delivers)
// from unpacked frames, so the reassembler can be fed exact, lossy or hostile streams.
#pragma once

#include <cstdint>
#include <span>
#include <vector>

#include "sqpose/hal/kinect_protocol.hpp"

namespace sqpose::hal::kinect::test {

using Packet = std::vector<std::uint8_t>;

/// The 242 packets of one frame; advances `seq` by 242.
inline std::vector<Packet> frame_packets(std::span<const std::uint16_t> pixels, std::uint8_t& seq,
                                         std::uint32_t timestamp) {
  std::vector<std::uint8_t> packed(kDepthPackedBytes);
  pack_11bit(pixels, packed);
  std::vector<Packet> out;
  for (std::uint32_t i = 0; i < kDepthPacketsPerFrame; ++i) {
    const std::size_t n = i + 1 == kDepthPacketsPerFrame ? kDepthLastPayloadBytes : kDepthPayloadBytes;
    Packet p(kPacketHeaderBytes + n);
    PacketHeader h;
    h.flag = static_cast<std::uint8_t>(
        kStreamDepth + (i == 0 ? kStartOfFrame : i + 1 == kDepthPacketsPerFrame ? kEndOfFrame
                                                                                : kMiddleOfFrame));
    h.sequence = seq++;
    h.timestamp = timestamp;
    write_packet_header(h, p);
    std::copy(packed.begin() + static_cast<std::ptrdiff_t>(i * kDepthPayloadBytes),
              packed.begin() + static_cast<std::ptrdiff_t>(i * kDepthPayloadBytes + n),
              p.begin() + kPacketHeaderBytes);
    out.push_back(std::move(p));
  }
  return out;
}

/// A frame whose every pixel depends on (frame number, pixel index), never 2047.
inline std::vector<std::uint16_t> pattern_frame(std::uint32_t k) {
  std::vector<std::uint16_t> v(capacity::kDepthPixels);
  for (std::size_t i = 0; i < v.size(); ++i) {
    v[i] = static_cast<std::uint16_t>((i * 7 + k * 131 + (i >> 9)) % 2000);
  }
  return v;
}

/// Pixel range [first, last) wholly inside the bytes of packet `index`.
struct PixelRange {
  std::size_t first, last;
};
inline PixelRange pixels_inside_packet(std::uint32_t index, std::size_t bytes) {
  const std::size_t bit0 = std::size_t{index} * kDepthPayloadBytes * 8;
  const std::size_t bit1 = bit0 + bytes * 8;
  return {(bit0 + 10) / 11, bit1 / 11};
}

}  // namespace sqpose::hal::kinect::test
