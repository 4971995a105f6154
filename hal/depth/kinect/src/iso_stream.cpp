// SPDX-License-Identifier: BSD-3-Clause
#include "iso_stream.hpp"

namespace sqpose::hal::kinect {

namespace {
timeval to_timeval(std::chrono::microseconds d) noexcept {
  return timeval{static_cast<time_t>(d.count() / 1'000'000), static_cast<suseconds_t>(d.count() % 1'000'000)};
}
}  // namespace

Status IsoStream::start(libusb_context* ctx, libusb_device_handle* handle, int iso_packet_size) noexcept {
  ctx_ = ctx;
  const std::size_t per_transfer = static_cast<std::size_t>(iso_packet_size) * kIsoPacketsPerTransfer;
  buffers_.assign(per_transfer * kIsoTransfers, 0);
  reassembler_.reset();
  ticks_.reset();
  have_last_tick_ = false;
  stopping_ = false;
  for (int i = 0; i < kIsoTransfers; ++i) {
    usb::Transfer t(libusb_alloc_transfer(kIsoPacketsPerTransfer));
    if (!t) return Status(Errc::io, "cannot allocate a libusb transfer");
    libusb_fill_iso_transfer(t.get(), handle, kEndpointDepth,
                             buffers_.data() + static_cast<std::size_t>(i) * per_transfer,
                             static_cast<int>(per_transfer), kIsoPacketsPerTransfer,
                             &IsoStream::on_transfer, this, 0);
    libusb_set_iso_packet_lengths(t.get(), static_cast<unsigned>(iso_packet_size));
    transfers_.push_back(std::move(t));
  }
  // libfreenect submits the transfers first, then starts the stream.
  for (const usb::Transfer& t : transfers_) {
    const int r = libusb_submit_transfer(t.get());
    if (r != 0) return usb::error(r, "cannot submit a depth transfer");
    ++in_flight_;
  }
  events_ = std::thread([this] {
    while (in_flight_.load() > 0 && !abandon_.load()) {
      timeval tv = to_timeval(kEventWait);
      libusb_handle_events_timeout_completed(ctx_, &tv, nullptr);
    }
  });
  return Status();
}

void IsoStream::stop() noexcept {
  stopping_ = true;
  for (const usb::Transfer& t : transfers_) (void)libusb_cancel_transfer(t.get());
  // Wait (bounded) for every transfer to come back; the event thread exits then.
  for (int i = 0; i < kTransferReturnPolls && in_flight_.load() > 0; ++i) {
    if (events_.joinable()) {
      std::this_thread::sleep_for(kTransferReturnPollInterval);
    } else {  // failed before the thread started: run the events here
      timeval tv = to_timeval(kTransferReturnPollInterval);
      libusb_handle_events_timeout_completed(ctx_, &tv, nullptr);
    }
  }
  const bool all_back = in_flight_.load() == 0;
  abandon_ = !all_back;  // a transfer that never returns must not hang shutdown
  if (events_.joinable()) events_.join();
  abandon_ = false;
  if (!all_back) {
    // Leak them: freeing a transfer libusb still owns would be worse.
    for (usb::Transfer& t : transfers_) (void)t.release();
  }
  transfers_.clear();
  in_flight_ = 0;
}

DepthStats IsoStream::stats() const noexcept {
  std::lock_guard lock(stats_mutex_);
  return stats_;
}

void LIBUSB_CALL IsoStream::on_transfer(libusb_transfer* t) {
  static_cast<IsoStream*>(t->user_data)->handle_transfer(t);
}

void IsoStream::handle_transfer(libusb_transfer* t) noexcept {
  switch (t->status) {
    case LIBUSB_TRANSFER_COMPLETED: {
      // libusb has no per-packet times: the transfer completed now, and each packet
      // after a frame's last one took one 125 us microframe (see on_frame()).
      transfer_done_ns_ = clock_.now_ns();
      for (int i = 0; i < t->num_iso_packets; ++i) {
        packets_after_ = t->num_iso_packets - 1 - i;
        const libusb_iso_packet_descriptor& d = t->iso_packet_desc[i];
        if (d.status != LIBUSB_TRANSFER_COMPLETED) {
          ++transport_errors_;  // the sequence gap will show in the frame's loss count
          continue;
        }
        const std::uint8_t* p = libusb_get_iso_packet_buffer_simple(t, static_cast<unsigned>(i));
        reassembler_.push({p, d.actual_length});
      }
      publish_reassembler_stats();
      break;
    }
    case LIBUSB_TRANSFER_NO_DEVICE:
      mark_lost();
      --in_flight_;
      return;
    case LIBUSB_TRANSFER_CANCELLED:
      --in_flight_;
      return;
    default:
      break;  // errors and stalls: resubmit, the gap is counted by the reassembler
  }
  if (stopping_.load()) {
    --in_flight_;
    return;
  }
  const int r = libusb_submit_transfer(t);
  if (r != 0) {
    --in_flight_;
    if (r == LIBUSB_ERROR_NO_DEVICE) mark_lost();
  }
}

// Called by the reassembler on the event thread.
void IsoStream::on_frame(const AssembledFrame& f) noexcept {
  const std::uint64_t t = ticks_.unwrap(f.timestamp);
  std::uint32_t missing = 0;
  if (have_last_tick_) missing = frames_missing(t - last_tick_);
  have_last_tick_ = true;
  last_tick_ = t;
  sequence_ += missing;
  pending_dropped_ += missing;
  const int slot = ring_.acquire();
  std::lock_guard lock(stats_mutex_);
  stats_.frames_dropped += missing;
  if (slot < 0) {  // every slot is held by the consumer: this frame is lost
    ++stats_.frames_dropped;
    ++pending_dropped_;
    ++sequence_;
    return;
  }
  unpack_11bit(f.packed, ring_.pixels(slot));
  DepthFrame meta;
  meta.sequence = sequence_++;
  meta.host_ns = transfer_done_ns_ - MonoNs{packets_after_} * kMicroframeNs;
  meta.device_ticks = t;
  meta.lost_packets = f.lost_packets;
  meta.short_packets = f.short_packets;
  meta.dropped_before = pending_dropped_;
  pending_dropped_ = 0;
  ++stats_.frames;
  if (!meta.complete()) ++stats_.frames_incomplete;
  ring_.publish(slot, meta);
}

void IsoStream::mark_lost() noexcept {
  if (!lost_.exchange(true)) {
    {
      std::lock_guard lock(stats_mutex_);
      ++stats_.disconnects;
    }
    state_ = SourceState::disconnected;
    ring_.set_error(Errc::no_device);
  }
}

void IsoStream::publish_reassembler_stats() noexcept {
  const ReassemblerStats& r = reassembler_.stats();
  std::lock_guard lock(stats_mutex_);
  stats_.packets = r.packets;
  stats_.packets_lost = r.lost;
  stats_.packets_garbage = r.garbage;
  stats_.packets_duplicate = r.duplicates;
  stats_.packets_recovered = r.recovered;
  stats_.resyncs = r.resyncs;
}

}  // namespace sqpose::hal::kinect
