// SPDX-License-Identifier: BSD-3-Clause
#include "sqpose/hal/kinect_protocol.hpp"

#include <cmath>
#include <cstring>

namespace sqpose::hal::kinect {

namespace {
std::uint16_t le16(const std::uint8_t* p) noexcept {
  return static_cast<std::uint16_t>(p[0] | (p[1] << 8));
}
std::uint32_t le32(const std::uint8_t* p) noexcept {
  return std::uint32_t{p[0]} | (std::uint32_t{p[1]} << 8) | (std::uint32_t{p[2]} << 16) |
         (std::uint32_t{p[3]} << 24);
}
void put16(std::uint8_t* p, std::uint16_t v) noexcept {
  p[0] = static_cast<std::uint8_t>(v);
  p[1] = static_cast<std::uint8_t>(v >> 8);
}
float lefloat(const std::uint8_t* p) noexcept {
  const std::uint32_t bits = le32(p);
  float f;
  std::memcpy(&f, &bits, sizeof f);
  return f;
}
}  // namespace

std::optional<PacketHeader> parse_packet_header(std::span<const std::uint8_t> packet) noexcept {
  if (packet.size() < kPacketHeaderBytes || packet[0] != 'R' || packet[1] != 'B') {
    return std::nullopt;
  }
  PacketHeader h;
  h.flag = packet[3];
  h.sequence = packet[5];
  h.timestamp = le32(packet.data() + 8);
  return h;
}

void write_packet_header(const PacketHeader& h, std::span<std::uint8_t> out) noexcept {
  SQPOSE_ASSERT(out.size() >= kPacketHeaderBytes);
  std::memset(out.data(), 0, kPacketHeaderBytes);
  out[0] = 'R';
  out[1] = 'B';
  out[3] = h.flag;
  out[5] = h.sequence;
  for (int i = 0; i < 4; ++i) out[8 + i] = static_cast<std::uint8_t>(h.timestamp >> (8 * i));
}

void unpack_11bit(std::span<const std::uint8_t> packed, std::span<std::uint16_t> out) noexcept {
  SQPOSE_ASSERT(packed.size() * 8 >= out.size() * 11);
  // MSB-first bit stream: shift bytes in from the right, take 11 bits off the top.
  std::uint32_t acc = 0;
  int bits = 0;
  std::size_t o = 0, i = 0;
  while (o < out.size()) {
    acc = (acc << 8) | packed[i++];
    bits += 8;
    if (bits >= 11) {
      bits -= 11;
      out[o++] = static_cast<std::uint16_t>((acc >> bits) & 0x7FF);
      acc &= (1u << bits) - 1;
    }
  }
}

void pack_11bit(std::span<const std::uint16_t> values, std::span<std::uint8_t> packed) noexcept {
  SQPOSE_ASSERT(packed.size() * 8 >= values.size() * 11);
  std::uint32_t acc = 0;
  int bits = 0;
  std::size_t o = 0;
  for (std::uint16_t v : values) {
    acc = (acc << 11) | (v & 0x7FFu);
    bits += 11;
    while (bits >= 8) {
      bits -= 8;
      packed[o++] = static_cast<std::uint8_t>(acc >> bits);
      acc &= (1u << bits) - 1;
    }
  }
  if (bits > 0) packed[o++] = static_cast<std::uint8_t>(acc << (8 - bits));
}

std::uint64_t TickUnwrapper::unwrap(std::uint32_t ticks) noexcept {
  if (!started_) {
    started_ = true;
    last_ = ticks;
    total_ = ticks;
    return total_;
  }
  total_ += static_cast<std::uint32_t>(ticks - last_);  // forward distance, mod 2^32
  last_ = ticks;
  return total_;
}

std::uint32_t frames_missing(std::uint64_t delta_ticks) noexcept {
  const double periods = static_cast<double>(delta_ticks) / kDepthFramePeriodTicks;
  const double whole = std::floor(periods + 0.5);
  return whole <= 1.0 ? 0u : static_cast<std::uint32_t>(whole - 1.0);
}

Result<std::size_t> build_command(Opcode cmd, std::uint16_t tag,
                                  std::span<const std::uint16_t> payload,
                                  std::span<std::uint8_t> out) noexcept {
  const std::size_t bytes = kCmdHeaderBytes + payload.size() * 2;
  if (bytes > kCmdMaxBytes || bytes > out.size()) {
    return unexpected(Errc::capacity_exceeded, "Kinect command too long");
  }
  out[0] = 'G';
  out[1] = 'M';
  put16(&out[2], static_cast<std::uint16_t>(payload.size()));  // length in 16-bit words
  put16(&out[4], static_cast<std::uint16_t>(cmd));
  put16(&out[6], tag);
  for (std::size_t i = 0; i < payload.size(); ++i) put16(&out[kCmdHeaderBytes + 2 * i], payload[i]);
  return bytes;
}

std::optional<std::uint16_t> reply_tag(std::span<const std::uint8_t> reply) noexcept {
  if (reply.size() < kCmdHeaderBytes || reply[0] != 'R' || reply[1] != 'B') return std::nullopt;
  return le16(&reply[6]);
}

Result<std::span<const std::uint8_t>> parse_reply(std::span<const std::uint8_t> reply,
                                                  Opcode cmd, std::uint16_t tag) noexcept {
  if (reply.size() < kCmdHeaderBytes) return unexpected(Errc::invalid_argument, "reply too short");
  if (reply[0] != 'R' || reply[1] != 'B') return unexpected(Errc::invalid_argument, "reply magic");
  const std::uint16_t words = le16(&reply[2]);
  if (le16(&reply[4]) != static_cast<std::uint16_t>(cmd)) {
    return unexpected(Errc::invalid_argument, "reply answers another command");
  }
  if (le16(&reply[6]) != tag) return unexpected(Errc::invalid_argument, "reply tag mismatch");
  if (std::size_t{words} * 2 != reply.size() - kCmdHeaderBytes) {
    return unexpected(Errc::invalid_argument, "reply length field disagrees");
  }
  return reply.subspan(kCmdHeaderBytes);
}

Result<ZeroPlane> parse_zero_plane(std::span<const std::uint8_t> payload) noexcept {
  if (payload.size() < kFixedParamsZeroPlaneOffset + 16) {
    return unexpected(Errc::invalid_argument, "fixed-params reply too short for zero plane");
  }
  const std::uint8_t* p = payload.data() + kFixedParamsZeroPlaneOffset;
  ZeroPlane z;
  z.dcmos_emitter_distance = lefloat(p);
  z.dcmos_rcmos_distance = lefloat(p + 4);
  z.reference_distance = lefloat(p + 8);
  z.reference_pixel_size = lefloat(p + 12);
  return z;
}

}  // namespace sqpose::hal::kinect
