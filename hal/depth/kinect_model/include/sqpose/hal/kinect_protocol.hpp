// SPDX-License-Identifier: BSD-3-Clause
// Kinect v1 (Xbox 360 model 1414) camera protocol facts and the pure pieces of it: the
// "GM"/"RB" vendor control commands, the 12-byte isochronous packet header, the 11-bit
// packed depth format and the device clock. No libusb here: everything is bytes in, bytes
// out, so it is tested without a device. Sources: OpenKinect/libfreenect (src/cameras.c,
// src/flags.c) and the kernel's gspca kinect driver, as summarised in the project's HAL
// research note; no code was taken from them.
#pragma once

#include <cstddef>
#include <cstdint>
#include <optional>
#include <span>

#include "sqpose/core/status.hpp"
#include "sqpose/hal/capacity.hpp"

namespace sqpose::hal::kinect {

// ---- USB identity and endpoints ----
inline constexpr std::uint16_t kVendorMicrosoft = 0x045e;
inline constexpr std::uint16_t kProductCamera = 0x02ae;  ///< The camera of the 1414.
inline constexpr std::uint16_t kBcdDevice1414 = 0x010b;  ///< Model 1414 (has the motor).
inline constexpr std::uint8_t kEndpointVideo = 0x81;
inline constexpr std::uint8_t kEndpointDepth = 0x82;
inline constexpr int kIsoPacketSize = 1920;       ///< Slot size of one iso packet.
inline constexpr int kIsoPacketsPerTransfer = 16; ///< libfreenect's Linux choice...
inline constexpr int kIsoTransfers = 16;          ///< ...16 x 16 (at most 1000 packets).
inline constexpr unsigned kControlTimeoutMs = 500;
/// A command that times out is sent this many times in all (it is idempotent; see
/// KinectDepthSource). libfreenect waits without a limit; sqpose bounds each try instead.
inline constexpr int kCommandAttempts = 3;
/// How long a late reply to a timed-out command is waited for before the command is resent.
inline constexpr unsigned kStaleReplyTimeoutMs = 50;

// ---- isochronous stream ----
inline constexpr std::size_t kPacketHeaderBytes = 12;
inline constexpr std::size_t kDepthPayloadBytes = 1748;  ///< Data bytes per depth packet.
inline constexpr std::size_t kDepthPackedBytes = capacity::kDepthPixels * 11 / 8;  // 422 400
inline constexpr std::uint32_t kDepthPacketsPerFrame =
    static_cast<std::uint32_t>((kDepthPackedBytes + kDepthPayloadBytes - 1) / kDepthPayloadBytes);
inline constexpr std::size_t kDepthLastPayloadBytes =
    kDepthPackedBytes - (kDepthPacketsPerFrame - 1) * kDepthPayloadBytes;
static_assert(kDepthPacketsPerFrame == 242 && kDepthLastPayloadBytes == 1132);

inline constexpr std::uint8_t kStreamDepth = 0x70;  ///< Flag base of the depth stream.
inline constexpr std::uint8_t kStreamVideo = 0x80;
inline constexpr std::uint8_t kStartOfFrame = 1;    ///< flag = base + 1
inline constexpr std::uint8_t kMiddleOfFrame = 2;   ///< flag = base + 2
inline constexpr std::uint8_t kEndOfFrame = 5;      ///< flag = base + 5

/// The 12-byte header of every iso packet: 'R' 'B', pad, flag, ?, seq, ?, ?, u32 LE ticks.
struct PacketHeader {
  std::uint8_t flag = 0;       ///< Stream base + kStartOfFrame / kMiddleOfFrame / kEndOfFrame.
  std::uint8_t sequence = 0;   ///< Per-stream 8-bit packet counter.
  std::uint32_t timestamp = 0; ///< Device clock (60 MHz), little-endian on the wire.
};
/// The header of `packet`, or nothing if it is too short or the magic is wrong.
std::optional<PacketHeader> parse_packet_header(std::span<const std::uint8_t> packet) noexcept;
/// Writes a header (for tests and recorders). `out` must hold kPacketHeaderBytes.
void write_packet_header(const PacketHeader& h, std::span<std::uint8_t> out) noexcept;

// ---- 11-bit packed depth ----
/// Unpacks MSB-first 11-bit values (8 pixels in 11 bytes). out.size() values are produced;
/// `packed` must hold at least out.size() * 11 / 8 bytes (rounded up).
/// Allocation: none.
void unpack_11bit(std::span<const std::uint8_t> packed, std::span<std::uint16_t> out) noexcept;
/// The inverse, for tests and for synthesising packet streams from recordings.
void pack_11bit(std::span<const std::uint16_t> values, std::span<std::uint8_t> packed) noexcept;

// ---- device clock ----
inline constexpr double kDeviceClockHz = 60e6;
/// Ticks between depth frames at 29.97 Hz (measured on a real recording: 329 of 345 deltas).
inline constexpr std::uint32_t kDepthFramePeriodTicks = 2'002'155;

/// Unwraps the 32-bit device clock (it wraps every 71.6 s) into 64 bits.
class TickUnwrapper {
 public:
  std::uint64_t unwrap(std::uint32_t ticks) noexcept;
  void reset() noexcept { started_ = false; }

 private:
  bool started_ = false;
  std::uint32_t last_ = 0;
  std::uint64_t total_ = 0;
};

/// Whole frames missing between two delivered frames `delta` ticks apart (0 if adjacent).
std::uint32_t frames_missing(std::uint64_t delta_ticks) noexcept;

// ---- "GM" / "RB" control commands (vendor control transfers on endpoint 0) ----
inline constexpr std::uint8_t kCmdRequestType = 0x40;  ///< vendor, host-to-device
inline constexpr std::uint8_t kReplyRequestType = 0xC0;
inline constexpr std::size_t kCmdHeaderBytes = 8;
inline constexpr std::size_t kCmdMaxBytes = 0x400;
inline constexpr std::size_t kReplyBufferBytes = 0x200;

enum class Opcode : std::uint16_t {
  read_register = 0x02,
  write_register = 0x03,
  fixed_params = 0x04,     ///< 322-byte reply on a 1414; zero-plane floats at byte 94.
  algorithm_params = 0x16, ///< param 0x00 -> const_shift (u16).
};

/// Builds "GM", len (words), cmd, tag, payload (LE u16 words) into `out`.
/// \return the command's length, or Errc::capacity_exceeded if it does not fit.
Result<std::size_t> build_command(Opcode cmd, std::uint16_t tag,
                                  std::span<const std::uint16_t> payload,
                                  std::span<std::uint8_t> out) noexcept;

/// The tag of an "RB" reply, or nothing if `reply` is shorter than a header or not one.
std::optional<std::uint16_t> reply_tag(std::span<const std::uint8_t> reply) noexcept;

/// Checks an "RB" reply against the command it answers.
/// \return the payload after the 8-byte header, or Errc::invalid_argument (short reply,
///         bad magic, cmd/tag mismatch, length field disagreeing with the byte count).
Result<std::span<const std::uint8_t>> parse_reply(std::span<const std::uint8_t> reply,
                                                  Opcode cmd, std::uint16_t tag) noexcept;

// ---- registers (opcode write_register) ----
namespace reg {
inline constexpr std::uint16_t kProjectorCycle = 0x105;  ///< 0 = no auto-cycle
inline constexpr std::uint16_t kDepthStream = 0x06;      ///< 0 stop, 2 start
inline constexpr std::uint16_t kDepthFormat = 0x12;      ///< 3 = 11-bit packed
inline constexpr std::uint16_t kDepthResolution = 0x13;  ///< 1 = 640x480
inline constexpr std::uint16_t kDepthFps = 0x14;         ///< 30
inline constexpr std::uint16_t kDepthMirror = 0x17;      ///< 0 = off
}  // namespace reg

struct RegisterWrite {
  std::uint16_t reg;
  std::uint16_t value;
  friend bool operator==(const RegisterWrite&, const RegisterWrite&) = default;
};
/// The depth start sequence, in order (after the iso transfers are submitted).
inline constexpr RegisterWrite kDepthStartSequence[] = {
    {reg::kProjectorCycle, 0}, {reg::kDepthStream, 0}, {reg::kDepthFormat, 3},
    {reg::kDepthResolution, 1}, {reg::kDepthFps, 30}, {reg::kDepthStream, 2},
    {reg::kDepthMirror, 0},
};
inline constexpr RegisterWrite kDepthStopSequence[] = {{reg::kDepthStream, 0}};

/// The factory calibration constants of one unit (opcodes fixed_params and
/// algorithm_params), the inputs of the device-calibrated depth conversion.
struct ZeroPlane {
  float dcmos_emitter_distance = 0;  ///< cm
  float dcmos_rcmos_distance = 0;    ///< cm (RGB registration only)
  float reference_distance = 0;      ///< cm
  float reference_pixel_size = 0;    ///< mm, at 1280 px width
  std::uint16_t const_shift = 0;
};
inline constexpr std::size_t kFixedParamsZeroPlaneOffset = 94;
/// Reads the four zero-plane floats (little-endian) from a fixed_params reply payload.
/// \return Errc::invalid_argument if the payload is too short.
Result<ZeroPlane> parse_zero_plane(std::span<const std::uint8_t> fixed_params_payload) noexcept;

}  // namespace sqpose::hal::kinect
