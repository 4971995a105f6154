// SPDX-License-Identifier: BSD-3-Clause
// The Kinect's depth stream: isochronous transfers on endpoint 0x82, resubmitted as they
// complete on a private thread that runs libusb's event loop, their packets fed to the
// reassembler, each completed frame unpacked into the source's ring with its host time,
// device ticks and loss counts. An unplug (a transfer's NO_DEVICE) sets the source's
// state to disconnected and wakes the consumer with Errc::no_device.
// Private to hal/depth/kinect. Allocation: start() (the transfers and their buffers, the
// thread); none per frame. Thread-safety: start()/stop() on the consumer's thread, the
// callbacks on the event thread; the counters are shared under a mutex.
#pragma once

#include <atomic>
#include <chrono>
#include <cstdint>
#include <mutex>
#include <thread>
#include <vector>

#include "sqpose/hal/clock.hpp"
#include "sqpose/hal/depth_frame_ring.hpp"
#include "sqpose/hal/depth_source.hpp"
#include "sqpose/hal/kinect_reassembler.hpp"
#include "usb.hpp"

namespace sqpose::hal::kinect {

/// How long the event thread waits for libusb events at a time: it bounds how late the
/// thread sees that a stop has given up on transfers that do not come back.
inline constexpr std::chrono::microseconds kEventWait{100'000};
/// A stop waits at most 300 x 10 ms = 3 s for its cancelled transfers to come back. They
/// do within a few microframes; one that never does (a host controller gone wrong) must
/// not hang the stop, and is left to libusb rather than freed.
inline constexpr int kTransferReturnPolls = 300;
inline constexpr std::chrono::microseconds kTransferReturnPollInterval{10'000};

class IsoStream final : public FrameSink {
 public:
  /// Frames go into `ring`; an unplug sets `state` to disconnected. Both must outlive it.
  IsoStream(const Clock& clock, DepthFrameRing& ring, std::atomic<SourceState>& state) noexcept
      : clock_(clock), ring_(ring), state_(state), reassembler_(*this) {}
  IsoStream(const IsoStream&) = delete;
  IsoStream& operator=(const IsoStream&) = delete;
  ~IsoStream() override { stop(); }

  /// Whether transfers exist (from start() until stop()).
  bool running() const noexcept { return !transfers_.empty(); }
  /// Allocates and submits the transfers and starts the event thread. On an error, what
  /// was set up is undone by stop() (the caller's teardown, as after any start).
  /// \return ok; Errc::io (no transfer could be allocated) or the libusb submit error.
  Status start(libusb_context* ctx, libusb_device_handle* handle, int iso_packet_size) noexcept;
  /// Completed transfers are not resubmitted from now on (before the stop commands go out).
  void stop_resubmitting() noexcept { stopping_ = true; }
  /// Cancels the transfers, waits (bounded) until they are back and ends the event thread.
  /// Safe when not running. The device and the context must outlive it (the destructor
  /// stops too).
  void stop() noexcept;

  /// Whether the device went away since clear_lost().
  bool lost() const noexcept { return lost_.load(); }
  void clear_lost() noexcept { lost_ = false; }
  /// Frames, drops, packets and disconnects (the rest of DepthStats is the caller's).
  DepthStats stats() const noexcept;

 private:
  static void LIBUSB_CALL on_transfer(libusb_transfer* t);
  void handle_transfer(libusb_transfer* t) noexcept;
  void on_frame(const AssembledFrame& f) noexcept override;
  void mark_lost() noexcept;
  void publish_reassembler_stats() noexcept;

  static constexpr MonoNs kMicroframeNs = 125'000;

  const Clock& clock_;
  DepthFrameRing& ring_;
  std::atomic<SourceState>& state_;
  libusb_context* ctx_ = nullptr;
  std::vector<usb::Transfer> transfers_;
  std::vector<std::uint8_t> buffers_;  // every transfer's packets, one after another
  std::atomic<int> in_flight_{0};
  std::atomic<bool> stopping_{false};
  std::atomic<bool> lost_{false};
  std::atomic<bool> abandon_{false};  // the event thread gives up on transfers still out
  std::thread events_;

  // ---- the event thread's, while streaming ----
  DepthReassembler reassembler_;
  TickUnwrapper ticks_;
  bool have_last_tick_ = false;
  std::uint64_t last_tick_ = 0;
  std::uint64_t sequence_ = 0;
  std::uint32_t pending_dropped_ = 0;
  MonoNs transfer_done_ns_ = 0;  // when the transfer being parsed completed
  int packets_after_ = 0;        // packets after the one being parsed in that transfer
  std::uint64_t transport_errors_ = 0;

  mutable std::mutex stats_mutex_;
  DepthStats stats_;
};

}  // namespace sqpose::hal::kinect
