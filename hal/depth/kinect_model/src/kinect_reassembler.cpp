// SPDX-License-Identifier: BSD-3-Clause
#include "sqpose/hal/kinect_reassembler.hpp"

#include <cstring>

namespace sqpose::hal::kinect {

void DepthReassembler::reset() noexcept {
  synced_ = false;
  in_frame_ = false;
  next_index_ = 0;
}

void DepthReassembler::begin_frame(std::uint32_t timestamp) noexcept {
  std::memset(buffer_.data(), kFill, buffer_.size());
  got_.reset();
  lost_ = short_ = received_ = 0;
  timestamp_ = timestamp;
  in_frame_ = true;
}

void DepthReassembler::place(std::uint32_t index, std::span<const std::uint8_t> data) noexcept {
  const std::size_t slot = slot_bytes(index);
  std::memcpy(buffer_.data() + std::size_t{index} * kDepthPayloadBytes, data.data(), data.size());
  if (data.size() < slot) {
    ++short_;
    ++stats_.short_packets;
  }
  got_.set(index);
  ++received_;
  ++stats_.packets;
}

void DepthReassembler::emit() noexcept {
  AssembledFrame f;
  f.packed = buffer_;
  f.timestamp = timestamp_;
  f.lost_packets = lost_;
  f.short_packets = short_;
  f.received_packets = received_;
  ++stats_.frames;
  if (lost_ || short_) ++stats_.frames_incomplete;
  in_frame_ = false;
  next_index_ = 0;
  sink_.on_frame(f);
}

void DepthReassembler::start_with_sof(std::uint8_t seq, std::uint32_t timestamp,
                                      std::span<const std::uint8_t> data) noexcept {
  synced_ = true;
  begin_frame(timestamp);
  place(0, data);
  next_index_ = 1;
  expected_seq_ = static_cast<std::uint8_t>(seq + 1);
}

void DepthReassembler::resync(std::uint8_t kind, std::uint8_t seq, std::uint32_t timestamp,
                              std::span<const std::uint8_t> data) noexcept {
  ++stats_.resyncs;
  if (in_frame_) stats_.lost -= lost_;  // an abandoned frame's holes are not frame loss
  in_frame_ = false;
  synced_ = false;
  next_index_ = 0;
  if (kind == kStartOfFrame && data.size() <= slot_bytes(0)) {
    start_with_sof(seq, timestamp, data);
  }
}

void DepthReassembler::push(std::span<const std::uint8_t> packet) noexcept {
  if (packet.empty()) {
    ++stats_.ignored_empty;
    return;
  }
  const auto header = parse_packet_header(packet);
  if (!header || header->flag <= kStreamDepth || header->flag > kStreamDepth + kEndOfFrame) {
    ++stats_.garbage;
    return;
  }
  const std::uint8_t kind = static_cast<std::uint8_t>(header->flag - kStreamDepth);
  if (kind != kStartOfFrame && kind != kMiddleOfFrame && kind != kEndOfFrame) {
    ++stats_.garbage;
    return;
  }
  const std::uint8_t seq = header->sequence;
  const auto data = packet.subspan(kPacketHeaderBytes);

  if (!synced_) {
    if (kind == kStartOfFrame && data.size() <= slot_bytes(0)) {
      start_with_sof(seq, header->timestamp, data);
    } else {
      ++stats_.unsynced;
    }
    return;
  }

  const std::uint8_t gap = static_cast<std::uint8_t>(seq - expected_seq_);
  if (gap >= 128) {
    // Behind the stream: a late (reordered) packet or a duplicate.
    const std::uint32_t back = 256u - gap;
    if (in_frame_ && back <= next_index_) {
      const std::uint32_t index = next_index_ - back;
      if (!got_.test(index) && kind == expected_kind(index) && data.size() <= slot_bytes(index)) {
        place(index, data);
        --lost_;
        --stats_.lost;
        ++stats_.recovered;
        return;
      }
    }
    ++stats_.duplicates;
    return;
  }
  if (gap > kMaxGap) {
    resync(kind, seq, header->timestamp, data);
    return;
  }

  std::uint32_t index = next_index_ + gap;
  if (index >= kPackets) {
    // The end of the frame was lost: finish it with its tail as holes, go on in the next.
    if (in_frame_) {
      lost_ += kPackets - next_index_;
      stats_.lost += kPackets - next_index_;
      emit();
    }
    index -= kPackets;
    begin_frame(header->timestamp);
    lost_ = index;
    stats_.lost += index;
  } else {
    if (!in_frame_) begin_frame(header->timestamp);  // its start packet(s) were lost
    lost_ += gap;
    stats_.lost += gap;
  }

  if (kind != expected_kind(index)) {
    resync(kind, seq, header->timestamp, data);
    return;
  }
  expected_seq_ = static_cast<std::uint8_t>(seq + 1);
  next_index_ = index + 1;
  if (data.size() > slot_bytes(index)) {
    ++stats_.garbage;  // too long for its slot: do not trust it; the slot stays a hole
    ++lost_;
    ++stats_.lost;
  } else {
    place(index, data);
  }
  if (kind == kEndOfFrame) {
    timestamp_ = header->timestamp;
    emit();
  }
}

}  // namespace sqpose::hal::kinect
