// SPDX-License-Identifier: BSD-3-Clause
#include "control_channel.hpp"

#include <cstring>
#include <thread>

#include "sqpose/hal/depth_convert.hpp"

namespace sqpose::hal::kinect {

void ControlChannel::begin_session(libusb_device_handle* handle) noexcept {
  handle_ = handle;
  tag_ = 0;
  unresponsive_ = false;
  drop_stale_reply();
}

// A command that times out (the camera missed it, or the host was too busy to see the
// answer in time) is sent again with the same tag. That is safe because every command
// sqpose sends is idempotent (a parameter read, a register write of a fixed value). A
// reply to an earlier send that is there by then is read and dropped before the next
// send; one that comes later still carries this command's tag and answers it, and the
// resend's own answer, one tag behind the next command's, is dropped there.
Result<std::size_t> ControlChannel::command(Opcode op, std::span<const std::uint16_t> payload,
                                            std::span<std::uint8_t> reply_payload) noexcept {
  Result<std::size_t> r = command_once(op, payload, reply_payload);
  for (int attempt = 1; attempt < kCommandAttempts && !r && r.error().code == Errc::timeout; ++attempt) {
    ++retries_;
    drop_stale_reply();
    r = command_once(op, payload, reply_payload);
  }
  unresponsive_ = !r && r.error().code == Errc::timeout;
  return r;
}

// Reads and drops a reply waiting unread (an answer that came after the host gave up).
void ControlChannel::drop_stale_reply() noexcept {
  std::uint8_t stale[kReplyBufferBytes];
  (void)libusb_control_transfer(handle_, kReplyRequestType, 0, 0, 0, stale, sizeof stale,
                                kStaleReplyTimeoutMs);
}

Result<std::size_t> ControlChannel::command_once(Opcode op, std::span<const std::uint16_t> payload,
                                                 std::span<std::uint8_t> reply_payload) noexcept {
  std::uint8_t out[kCmdMaxBytes];
  auto n = build_command(op, tag_, payload, out);
  if (!n) return unexpected(n.error());
  const int r = libusb_control_transfer(handle_, kCmdRequestType, 0, 0, 0, out,
                                        static_cast<std::uint16_t>(*n), kControlTimeoutMs);
  if (r < 0) return unexpected(usb::error(r, "Kinect command not accepted"));
  std::uint8_t in[kReplyBufferBytes];
  auto got = await_reply(in);
  if (!got) return unexpected(got.error());
  auto p = parse_reply({in, *got}, op, tag_);
  if (!p) return unexpected(p.error());
  ++tag_;
  const std::size_t m = p->size() < reply_payload.size() ? p->size() : reply_payload.size();
  std::memcpy(reply_payload.data(), p->data(), m);
  return p->size();
}

Result<std::size_t> ControlChannel::await_reply(std::span<std::uint8_t> in) noexcept {
  int r = 0;
  for (int poll = 0; poll < kReplyPolls; ++poll) {
    r = libusb_control_transfer(handle_, kReplyRequestType, 0, 0, 0, in.data(),
                                static_cast<std::uint16_t>(in.size()), kControlTimeoutMs);
    if (r < 0) return unexpected(usb::error(r, "Kinect reply failed"));
    // A second answer to the command before this one (it was sent again after a
    // timeout, and in the end both sends were answered) is not this one's: dropped.
    const auto tag = reply_tag(in.first(static_cast<std::size_t>(r)));
    if (tag && *tag == static_cast<std::uint16_t>(tag_ - 1)) {
      r = 0;
      continue;
    }
    if (r > 0) break;
    std::this_thread::sleep_for(kReplyPollInterval);
  }
  if (r <= 0) return unexpected(Errc::timeout, "Kinect never replied");
  return static_cast<std::size_t>(r);
}

Status ControlChannel::write_register(std::uint16_t reg, std::uint16_t value) noexcept {
  const std::uint16_t payload[] = {reg, value};
  std::uint8_t reply[16];
  auto n = command(Opcode::write_register, payload, reply);
  if (!n) return n.error();
  if (*n != 2) return Status(Errc::io, "Kinect refused a register write");
  return Status();
}

Status ControlChannel::write_registers(std::span<const RegisterWrite> writes) noexcept {
  for (const RegisterWrite& w : writes) {
    const Status s = write_register(w.reg, w.value);
    if (!s.ok()) return s;
  }
  return Status();
}

Status ControlChannel::read_calibration(DepthCalibration& calibration) noexcept {
  const std::uint16_t zeros[5] = {};
  std::uint8_t fixed[kReplyBufferBytes];
  auto n = command(Opcode::fixed_params, zeros, fixed);
  if (!n && n.error().code == Errc::timeout) return n.error();
  if (!n) return Status();  // keep the fallback
  auto z = parse_zero_plane({fixed, *n});
  if (!z) return Status();
  std::uint8_t shift[16];
  auto m = command(Opcode::algorithm_params, zeros, shift);
  if (!m && m.error().code == Errc::timeout) return m.error();
  if (!m || *m < 2) return Status();
  z->const_shift = static_cast<std::uint16_t>(shift[0] | (shift[1] << 8));
  auto c = device_calibration(*z);
  if (c) calibration = *c;
  return Status();
}

}  // namespace sqpose::hal::kinect
