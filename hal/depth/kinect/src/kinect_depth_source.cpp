// SPDX-License-Identifier: BSD-3-Clause
#include "sqpose/hal/kinect_depth_source.hpp"

#include <libusb.h>

#include <atomic>
#include <cstring>
#include <mutex>
#include <thread>
#include <vector>

#include "sqpose/hal/depth_convert.hpp"
#include "sqpose/hal/depth_frame_ring.hpp"
#include "sqpose/hal/kinect_protocol.hpp"
#include "sqpose/hal/kinect_reassembler.hpp"

namespace sqpose::hal {

namespace {

Error usb_error(int code, const char* detail) noexcept {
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

}  // namespace

struct KinectDepthSource::Impl final : kinect::FrameSink {
  Impl(Options o, const Clock& c)
      : options(o), clock(c), ring(capacity::kDepthWidth, capacity::kDepthHeight),
        reassembler(*this), calibration(kinect::fallback_calibration()) {}

  // ---- configuration and long-lived state ----
  Options options;
  const Clock& clock;
  DepthFrameRing ring;
  kinect::DepthReassembler reassembler;  // touched by the event thread only while streaming
  DepthCalibration calibration;

  libusb_context* ctx = nullptr;
  libusb_device_handle* handle = nullptr;
  std::uint16_t tag = 0;
  int iso_packet_size = kinect::kIsoPacketSize;

  std::vector<libusb_transfer*> transfers;
  std::vector<std::uint8_t> transfer_buffers;
  std::atomic<int> in_flight{0};
  std::atomic<bool> stopping{false};
  std::atomic<bool> lost{false};
  bool unresponsive = false;  // the last command timed out on every attempt
  std::atomic<bool> abandon{false};
  std::thread events;

  std::atomic<SourceState> state{SourceState::stopped};
  bool want_streaming = false;
  MonoNs next_reopen_ns = 0;
  MonoNs backoff_ns = 0;

  // ---- frame bookkeeping (event thread), published under stats_mutex ----
  kinect::TickUnwrapper ticks;
  bool have_last_tick = false;
  std::uint64_t last_tick = 0;
  std::uint64_t sequence = 0;
  std::uint32_t pending_dropped = 0;
  static constexpr MonoNs kMicroframeNs = 125'000;
  MonoNs transfer_done_ns = 0;  // when the transfer being parsed completed
  int packets_after = 0;        // packets after the one being parsed in that transfer
  mutable std::mutex stats_mutex;
  DepthStats stats;
  std::uint64_t transport_errors = 0;

  // Called by the reassembler on the event thread.
  void on_frame(const kinect::AssembledFrame& f) noexcept override {
    const std::uint64_t t = ticks.unwrap(f.timestamp);
    std::uint32_t missing = 0;
    if (have_last_tick) missing = kinect::frames_missing(t - last_tick);
    have_last_tick = true;
    last_tick = t;
    sequence += missing;
    pending_dropped += missing;
    const int slot = ring.acquire();
    std::lock_guard lock(stats_mutex);
    stats.frames_dropped += missing;
    if (slot < 0) {  // every slot is held by the consumer: this frame is lost
      ++stats.frames_dropped;
      ++pending_dropped;
      ++sequence;
      return;
    }
    kinect::unpack_11bit(f.packed, ring.pixels(slot));
    DepthFrame meta;
    meta.sequence = sequence++;
    meta.host_ns = transfer_done_ns - MonoNs{packets_after} * kMicroframeNs;
    meta.device_ticks = t;
    meta.lost_packets = f.lost_packets;
    meta.short_packets = f.short_packets;
    meta.dropped_before = pending_dropped;
    pending_dropped = 0;
    ++stats.frames;
    if (!meta.complete()) ++stats.frames_incomplete;
    ring.publish(slot, meta);
  }

  static void LIBUSB_CALL on_transfer(libusb_transfer* t) {
    auto* self = static_cast<Impl*>(t->user_data);
    self->handle_transfer(t);
  }

  void handle_transfer(libusb_transfer* t) noexcept {
    switch (t->status) {
      case LIBUSB_TRANSFER_COMPLETED: {
        // libusb has no per-packet times: the transfer completed now, and each packet
        // after a frame's last one took one 125 us microframe (see on_frame()).
        transfer_done_ns = clock.now_ns();
        for (int i = 0; i < t->num_iso_packets; ++i) {
          packets_after = t->num_iso_packets - 1 - i;
          const libusb_iso_packet_descriptor& d = t->iso_packet_desc[i];
          if (d.status != LIBUSB_TRANSFER_COMPLETED) {
            ++transport_errors;  // the sequence gap will show in the frame's loss count
            continue;
          }
          const std::uint8_t* p = libusb_get_iso_packet_buffer_simple(t, static_cast<unsigned>(i));
          reassembler.push({p, d.actual_length});
        }
        publish_reassembler_stats();
        break;
      }
      case LIBUSB_TRANSFER_NO_DEVICE:
        mark_lost();
        --in_flight;
        return;
      case LIBUSB_TRANSFER_CANCELLED:
        --in_flight;
        return;
      default:
        break;  // errors and stalls: resubmit, the gap is counted by the reassembler
    }
    if (stopping.load()) {
      --in_flight;
      return;
    }
    const int r = libusb_submit_transfer(t);
    if (r != 0) {
      --in_flight;
      if (r == LIBUSB_ERROR_NO_DEVICE) mark_lost();
    }
  }

  void mark_lost() noexcept {
    if (!lost.exchange(true)) {
      {
        std::lock_guard lock(stats_mutex);
        ++stats.disconnects;
      }
      state = SourceState::disconnected;
      ring.set_error(Errc::no_device);
    }
  }

  void publish_reassembler_stats() noexcept {
    const kinect::ReassemblerStats& r = reassembler.stats();
    std::lock_guard lock(stats_mutex);
    stats.packets = r.packets;
    stats.packets_lost = r.lost;
    stats.packets_garbage = r.garbage;
    stats.packets_duplicate = r.duplicates;
    stats.packets_recovered = r.recovered;
    stats.resyncs = r.resyncs;
  }

  // ---- control commands ----
  /// One GM command and its RB reply. A command that times out (the camera missed it, or
  /// the host was too busy to see the answer in time) is sent again, up to
  /// kinect::kCommandAttempts times in all, with the same tag. That is safe because every
  /// command sqpose sends is idempotent (a parameter read, a register write of a fixed
  /// value). A reply to an earlier send that is there by then is read and dropped before
  /// the next send; one that comes later still carries this command's tag and answers it,
  /// and the resend's own answer, one tag behind the next command's, is dropped there.
  Result<std::size_t> command(kinect::Opcode op, std::span<const std::uint16_t> payload,
                              std::span<std::uint8_t> reply_payload) noexcept {
    Result<std::size_t> r = command_once(op, payload, reply_payload);
    for (int attempt = 1; attempt < kinect::kCommandAttempts && !r && r.error().code == Errc::timeout; ++attempt) {
      {
        std::lock_guard lock(stats_mutex);
        ++stats.command_retries;
      }
      drop_stale_reply();
      r = command_once(op, payload, reply_payload);
    }
    unresponsive = !r && r.error().code == Errc::timeout;
    return r;
  }

  /// Reads and drops a reply waiting unread (an answer that came after the host gave up).
  void drop_stale_reply() noexcept {
    std::uint8_t stale[kinect::kReplyBufferBytes];
    (void)libusb_control_transfer(handle, kinect::kReplyRequestType, 0, 0, 0, stale, sizeof stale,
                                  kinect::kStaleReplyTimeoutMs);
  }

  Result<std::size_t> command_once(kinect::Opcode op, std::span<const std::uint16_t> payload,
                                   std::span<std::uint8_t> reply_payload) noexcept {
    std::uint8_t out[kinect::kCmdMaxBytes];
    auto n = kinect::build_command(op, tag, payload, out);
    if (!n) return unexpected(n.error());
    int r = libusb_control_transfer(handle, kinect::kCmdRequestType, 0, 0, 0, out,
                                    static_cast<std::uint16_t>(*n), kinect::kControlTimeoutMs);
    if (r < 0) return unexpected(usb_error(r, "Kinect command not accepted"));
    // The reply is polled: the camera answers with zero bytes until it is ready.
    std::uint8_t in[kinect::kReplyBufferBytes];
    for (int attempt = 0; attempt < 50; ++attempt) {
      r = libusb_control_transfer(handle, kinect::kReplyRequestType, 0, 0, 0, in, sizeof in,
                                  kinect::kControlTimeoutMs);
      if (r < 0) return unexpected(usb_error(r, "Kinect reply failed"));
      // A second answer to the command before this one (it was sent again after a
      // timeout, and in the end both sends were answered) is not this one's: dropped.
      if (r >= 8 && in[0] == 'R' && in[1] == 'B' &&
          static_cast<std::uint16_t>(in[6] | (in[7] << 8)) == static_cast<std::uint16_t>(tag - 1)) {
        r = 0;
        continue;
      }
      if (r > 0) break;
      std::this_thread::sleep_for(std::chrono::milliseconds(1));
    }
    if (r <= 0) return unexpected(Errc::timeout, "Kinect never replied");
    auto p = kinect::parse_reply({in, static_cast<std::size_t>(r)}, op, tag);
    if (!p) return unexpected(p.error());
    ++tag;
    const std::size_t m = p->size() < reply_payload.size() ? p->size() : reply_payload.size();
    std::memcpy(reply_payload.data(), p->data(), m);
    return p->size();
  }

  Status write_register(std::uint16_t reg, std::uint16_t value) noexcept {
    const std::uint16_t payload[] = {reg, value};
    std::uint8_t reply[16];
    auto n = command(kinect::Opcode::write_register, payload, reply);
    if (!n) return n.error();
    if (*n != 2) return Status(Errc::io, "Kinect refused a register write");
    return Status();
  }

  /// The unit's own constants when it gives them; the fallback table when its answer is
  /// refused or unusable. \return ok, or the timeout of a camera that does not answer at
  /// all (it would not take the start sequence either).
  Status read_calibration() noexcept {
    const std::uint16_t zeros[5] = {};
    std::uint8_t fixed[kinect::kReplyBufferBytes];
    auto n = command(kinect::Opcode::fixed_params, zeros, fixed);
    if (!n && n.error().code == Errc::timeout) return n.error();
    if (!n) return Status();  // keep the fallback
    auto z = kinect::parse_zero_plane({fixed, *n});
    if (!z) return Status();
    std::uint8_t shift[16];
    auto m = command(kinect::Opcode::algorithm_params, zeros, shift);
    if (!m && m.error().code == Errc::timeout) return m.error();
    if (!m || *m < 2) return Status();
    z->const_shift = static_cast<std::uint16_t>(shift[0] | (shift[1] << 8));
    auto c = kinect::device_calibration(*z);
    if (c) calibration = *c;
    return Status();
  }

  // ---- open / stream ----
  Status open() noexcept {
    if (handle) return Status();
    if (!ctx) {
      const int r = libusb_init(&ctx);
      if (r != 0) {
        ctx = nullptr;
        return usb_error(r, "libusb_init failed");
      }
    }
    libusb_device** list = nullptr;
    const ssize_t count = libusb_get_device_list(ctx, &list);
    if (count < 0) return usb_error(static_cast<int>(count), "cannot list USB devices");
    Status result(Errc::no_device, "no Kinect v1 camera (045e:02ae) found");
    for (ssize_t i = 0; i < count && !handle; ++i) {
      libusb_device* dev = list[i];
      libusb_device_descriptor d{};
      if (libusb_get_device_descriptor(dev, &d) != 0) continue;
      if (d.idVendor != kinect::kVendorMicrosoft || d.idProduct != kinect::kProductCamera) continue;
      if (d.bcdDevice != kinect::kBcdDevice1414) {
        result = Status(Errc::unavailable, "Kinect camera is not a model 1414");
        continue;
      }
      libusb_device_handle* h = nullptr;
      const int r = libusb_open(dev, &h);
      if (r != 0) {
        result = usb_error(r, "cannot open the Kinect camera");
        continue;
      }
      if (options.serial != nullptr) {
        unsigned char serial[64] = {};
        const int s = libusb_get_string_descriptor_ascii(h, d.iSerialNumber, serial, sizeof serial);
        if (s < 0 || std::strcmp(reinterpret_cast<const char*>(serial), options.serial) != 0) {
          libusb_close(h);
          continue;
        }
      }
      const int ps = libusb_get_max_iso_packet_size(dev, kinect::kEndpointDepth);
      iso_packet_size = ps > 0 ? ps : kinect::kIsoPacketSize;
      handle = h;
    }
    libusb_free_device_list(list, 1);
    if (!handle) return result;

    // gspca_kinect binds this camera; take it over (not supported everywhere: ignore).
    (void)libusb_set_auto_detach_kernel_driver(handle, 1);
    const int r = libusb_claim_interface(handle, 0);
    if (r != 0) {
      libusb_close(handle);
      handle = nullptr;
      return usb_error(r, "cannot claim the Kinect camera interface");
    }
    tag = 0;
    lost = false;
    unresponsive = false;
    drop_stale_reply();  // an earlier session's, which would be taken for the first command's
    if (options.read_calibration) {
      const Status s = read_calibration();
      if (!s.ok()) {
        (void)libusb_release_interface(handle, 0);
        libusb_close(handle);
        handle = nullptr;
        return s;
      }
    }
    return Status();
  }

  Status start_stream() noexcept {
    if (!transfers.empty()) return Status();
    const std::size_t per_transfer =
        static_cast<std::size_t>(iso_packet_size) * kinect::kIsoPacketsPerTransfer;
    transfer_buffers.assign(per_transfer * kinect::kIsoTransfers, 0);
    reassembler.reset();
    ticks.reset();
    have_last_tick = false;
    stopping = false;
    for (int i = 0; i < kinect::kIsoTransfers; ++i) {
      libusb_transfer* t = libusb_alloc_transfer(kinect::kIsoPacketsPerTransfer);
      if (!t) {
        teardown_stream();
        return Status(Errc::io, "cannot allocate a libusb transfer");
      }
      libusb_fill_iso_transfer(t, handle, kinect::kEndpointDepth,
                               transfer_buffers.data() + static_cast<std::size_t>(i) * per_transfer,
                               static_cast<int>(per_transfer), kinect::kIsoPacketsPerTransfer,
                               &Impl::on_transfer, this, 0);
      libusb_set_iso_packet_lengths(t, static_cast<unsigned>(iso_packet_size));
      transfers.push_back(t);
    }
    // libfreenect submits the transfers first, then starts the stream.
    for (libusb_transfer* t : transfers) {
      const int r = libusb_submit_transfer(t);
      if (r != 0) {
        teardown_stream();
        return usb_error(r, "cannot submit a depth transfer");
      }
      ++in_flight;
    }
    events = std::thread([this] {
      while (in_flight.load() > 0 && !abandon.load()) {
        timeval tv{0, 100'000};
        libusb_handle_events_timeout_completed(ctx, &tv, nullptr);
      }
    });
    for (const kinect::RegisterWrite& w : kinect::kDepthStartSequence) {
      const Status s = write_register(w.reg, w.value);
      if (!s.ok()) {
        teardown_stream();
        return s;
      }
    }
    state = SourceState::streaming;
    return Status();
  }

  void teardown_stream() noexcept {
    stopping = true;
    // A camera that did not answer the last command is not asked to stop: it would only
    // add another round of timeouts.
    if (handle && !lost.load() && !unresponsive) {
      for (const kinect::RegisterWrite& w : kinect::kDepthStopSequence) {
        (void)write_register(w.reg, w.value);
      }
    }
    for (libusb_transfer* t : transfers) (void)libusb_cancel_transfer(t);
    // Wait (bounded) for every transfer to come back; the event thread exits then.
    for (int i = 0; i < 300 && in_flight.load() > 0; ++i) {
      if (events.joinable()) {
        std::this_thread::sleep_for(std::chrono::milliseconds(10));
      } else {
        timeval tv{0, 10'000};
        libusb_handle_events_timeout_completed(ctx, &tv, nullptr);
      }
    }
    const bool all_back = in_flight.load() == 0;
    abandon = !all_back;  // a transfer that never returns must not hang shutdown
    if (events.joinable()) events.join();
    abandon = false;
    if (all_back) {
      for (libusb_transfer* t : transfers) libusb_free_transfer(t);
    }
    // else: leak them; freeing a transfer libusb still owns would be worse.
    transfers.clear();
    in_flight = 0;
  }

  void close_device() noexcept {
    teardown_stream();
    if (handle) {
      (void)libusb_release_interface(handle, 0);
      libusb_close(handle);
      handle = nullptr;
    }
  }

  ~Impl() override {
    close_device();
    if (ctx) libusb_exit(ctx);
  }

  Result<DepthFrame> try_reopen() noexcept {
    const MonoNs now = clock.now_ns();
    if (now < next_reopen_ns) return unexpected(Errc::no_device, "Kinect unplugged");
    close_device();
    ring.reset();
    Status s = open();
    if (s.ok()) s = start_stream();
    if (!s.ok()) {
      close_device();
      backoff_ns = backoff_ns == 0 ? options.reopen_backoff_min_ns
                                   : std::min(backoff_ns * 2, options.reopen_backoff_max_ns);
      next_reopen_ns = now + backoff_ns;
      state = SourceState::disconnected;
      return unexpected(Errc::no_device, "Kinect unplugged; reopen failed");
    }
    backoff_ns = 0;
    return unexpected(Errc::timeout, "Kinect reopened; waiting for frames");
  }
};

KinectDepthSource::KinectDepthSource(Options options, const Clock& clock)
    : impl_(std::make_unique<Impl>(options, clock)) {}

KinectDepthSource::~KinectDepthSource() = default;

Status KinectDepthSource::open() { return impl_->open(); }

void KinectDepthSource::close() noexcept {
  impl_->close_device();
  impl_->want_streaming = false;
  impl_->state = SourceState::stopped;
}

Status KinectDepthSource::start() {
  Status s = impl_->open();
  if (s.ok()) s = impl_->start_stream();
  impl_->want_streaming = s.ok();
  return s;
}

void KinectDepthSource::stop() noexcept {
  impl_->teardown_stream();
  impl_->ring.reset();
  impl_->want_streaming = false;
  impl_->state = SourceState::stopped;
}

Result<DepthFrame> KinectDepthSource::next_frame(int timeout_ms) {
  if (!impl_->want_streaming) return unexpected(Errc::unavailable, "Kinect not started");
  if (impl_->state.load() == SourceState::disconnected) {
    // Frames completed before the unplug still go out first.
    auto f = impl_->ring.try_take();
    if (f) return f;
    return impl_->try_reopen();
  }
  return impl_->ring.wait(timeout_ms);
}

void KinectDepthSource::release(const DepthFrame& frame) noexcept { impl_->ring.release(frame.slot); }

const DepthCalibration& KinectDepthSource::calibration() const noexcept {
  return impl_->calibration;
}

DepthStats KinectDepthSource::stats() const noexcept {
  std::lock_guard lock(impl_->stats_mutex);
  DepthStats s = impl_->stats;
  s.frames_overwritten = impl_->ring.overwritten();
  return s;
}

SourceState KinectDepthSource::state() const noexcept { return impl_->state.load(); }

Result<std::size_t> KinectDepthSource::list(std::span<KinectInfo> out) {
  libusb_context* ctx = nullptr;
  int r = libusb_init(&ctx);
  if (r != 0) return unexpected(usb_error(r, "libusb_init failed"));
  libusb_device** devs = nullptr;
  const ssize_t count = libusb_get_device_list(ctx, &devs);
  std::size_t n = 0;
  for (ssize_t i = 0; i < count && n < out.size(); ++i) {
    libusb_device_descriptor d{};
    if (libusb_get_device_descriptor(devs[i], &d) != 0) continue;
    if (d.idVendor != kinect::kVendorMicrosoft || d.idProduct != kinect::kProductCamera) continue;
    KinectInfo& info = out[n++];
    info = KinectInfo{};
    info.bus = libusb_get_bus_number(devs[i]);
    info.address = libusb_get_device_address(devs[i]);
    info.bcd_device = d.bcdDevice;
    libusb_device_handle* h = nullptr;
    if (libusb_open(devs[i], &h) == 0) {
      (void)libusb_get_string_descriptor_ascii(h, d.iSerialNumber,
                                               reinterpret_cast<unsigned char*>(info.serial),
                                               sizeof info.serial - 1);
      libusb_close(h);
    }
  }
  if (count >= 0) libusb_free_device_list(devs, 1);
  libusb_exit(ctx);
  if (count < 0) return unexpected(usb_error(static_cast<int>(count), "cannot list USB devices"));
  return n;
}

}  // namespace sqpose::hal
