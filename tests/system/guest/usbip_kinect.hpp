// SPDX-License-Identifier: BSD-3-Clause
// A Kinect v1 camera (045e:02ae, bcdDevice 0x010b, high speed) emulated in user space and
// attached to the kernel's vhci-hcd through an AF_UNIX socketpair, speaking the USB/IP
// data phase (CMD_SUBMIT / RET_SUBMIT, CMD_UNLINK / RET_UNLINK; 48-byte big-endian
// headers). The kernel enumerates it like any USB device; usbfs and libusb reach it
// through the real USB core. It answers the standard requests (descriptors, strings,
// configuration), the GM/RB vendor exchange the project's driver uses (register writes,
// fixed params with zero-plane constants, algorithm params with const_shift), and
// isochronous IN URBs on endpoint 0x82 with the depth packet stream of the frames it was
// given (12-byte headers, start/middle/end flags, 8-bit sequence, 60 MHz clock; every
// eighth microframe idle), paced at 125 us per packet slot. Packet loss is injectable:
// a packet left out of the stream is a sequence gap, as a lost iso packet is; so is a
// missed command (its URB never completes, as when the camera does not answer).
// Endpoint 0x81 (video) never completes. Runs in the guest VM of tests/system.
#pragma once

#include <atomic>
#include <cstdint>
#include <mutex>
#include <string>
#include <vector>

#include "sqpose/hal/kinect_protocol.hpp"

namespace sqpose::systest {

class UsbipKinect {
 public:
  struct Options {
    int vhci_port = 0;  ///< High-speed port of vhci_hcd.0 (0..7).
    std::string serial = "A00364A11700045A";
    bool pace = true;   ///< Complete iso URBs at 125 us per packet slot (false: at once).
    /// Packet slots (125 us each) from one frame's start to the next; idle (zero-length)
    /// packets fill what a frame does not use. 0: frames back to back (about 29 fps).
    /// 800 = 10 fps, lighter on an emulated machine.
    unsigned frame_slots = 0;
    /// Zero-plane constants reported by fixed_params / algorithm_params.
    hal::kinect::ZeroPlane zero_plane{7.5f, 2.4f, 120.0f, 0.1042f, 200};
  };
  struct Stats {
    std::uint64_t control = 0, iso_urbs = 0, frames = 0, packets = 0, packets_dropped = 0, unlinks = 0;
    std::uint64_t commands_missed = 0;
  };

  explicit UsbipKinect(Options o) : options_(std::move(o)) {}
  ~UsbipKinect();

  /// Frames (640x480 raw 11-bit) streamed in turn; frame k carries device clock
  /// 1000 + k * kDepthFramePeriodTicks. Set before attach().
  void set_frames(std::vector<std::vector<std::uint16_t>> frames) { frames_ = std::move(frames); }
  /// From the next frame on, leave packet `index` out of every frame whose number k
  /// satisfies k % every == every - 1 (every = 0: no loss). Thread-safe.
  void set_loss(std::uint32_t every, std::uint32_t index) noexcept {
    loss_index_ = index;
    loss_every_ = every;
  }
  /// The next `times` GM commands with opcode `op` are missed: their OUT URBs never
  /// complete (the host times out and unlinks them) and they have no effect. Counted per
  /// opcode, so a command the host sends again for reasons of its own (a slow guest)
  /// does not move the misses onto another one. Thread-safe; set before the driver starts.
  void miss(hal::kinect::Opcode op, unsigned times) noexcept {
    std::lock_guard lock(mutex_);
    miss_left_[static_cast<std::uint16_t>(op) & 0xff] = times;
  }
  /// Writes "port fd devid speed" to vhci_hcd.0/attach. \return "" or the error.
  std::string attach();
  /// Serves URBs until the kernel closes the socket (detach) or stop() is called.
  void serve();
  /// Asks the kernel to detach the port (an unplug). Thread-safe.
  std::string detach();
  /// Makes serve() return soon. Thread-safe.
  void stop() noexcept { stop_ = true; }

  Stats stats() const;
  std::vector<hal::kinect::RegisterWrite> writes() const;
  /// The frame number (k) the next start-of-frame packet will carry.
  std::uint64_t frames_started() const noexcept { return frame_k_.load(); }

 private:
  struct Pending {
    std::uint32_t seq;
    std::int32_t length;
    std::int32_t packets;
    std::int32_t start_frame;
    std::vector<std::uint32_t> iso;  // packets x (offset, length, actual, status), host order
    std::int64_t due_ns;
  };
  bool handle_submit(const std::uint8_t* hdr);
  bool handle_control(std::uint32_t seq, std::uint32_t dir, const std::uint8_t* setup,
                      const std::vector<std::uint8_t>& out_data, std::int32_t length);
  bool complete_iso(Pending& p);
  void refill();
  bool send_ret(std::uint32_t seq, std::int32_t status, const std::uint8_t* data, std::int32_t actual,
                std::int32_t packets, std::int32_t start_frame, const std::vector<std::uint32_t>* iso);
  void gm(const std::uint8_t* d, std::size_t n);

  Options options_;
  int fd_ = -1;
  std::atomic<bool> stop_{false};
  std::atomic<std::uint32_t> loss_every_{0}, loss_index_{0};
  unsigned miss_left_[256] = {};    // per opcode (low byte): sends still to miss (mutex_)
  std::vector<std::uint32_t> held_;  // seqnums of missed commands' URBs, until unlinked
  std::vector<std::vector<std::uint16_t>> frames_;
  std::vector<std::vector<std::uint8_t>> stream_;  // packets of the frame being sent
  std::size_t stream_pos_ = 0;
  std::atomic<std::uint64_t> frame_k_{0};
  std::uint8_t seq_ = 0;
  unsigned slot_ = 0;  // microframe counter: every eighth is idle
  unsigned frame_slot_ = 0;  // slots since the current frame started
  std::vector<Pending> pending_;
  std::int64_t next_due_ns_ = 0;
  std::vector<std::uint8_t> reply_;
  mutable std::mutex mutex_;
  Stats stats_{};
  std::vector<hal::kinect::RegisterWrite> writes_;
};

}  // namespace sqpose::systest
