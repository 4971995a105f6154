// SPDX-License-Identifier: BSD-3-Clause
// The fixed ring of depth frame buffers behind every DepthSource: allocated once at
// construction, then handed between one producer (a USB event thread, or the caller itself
// for replay) and one consumer without allocating. A slot is free, filling, ready or held.
// When the producer needs a slot and none is free, it takes the oldest ready frame (the
// consumer wants fresh frames, not a backlog) and counts it as overwritten.
// Thread-safety: one producer thread and one consumer thread; all members lock.
#pragma once

#include <condition_variable>
#include <cstdint>
#include <memory>
#include <mutex>
#include <span>

#include "sqpose/hal/capacity.hpp"
#include "sqpose/hal/depth_source.hpp"

namespace sqpose::hal {

class DepthFrameRing {
 public:
  static constexpr std::size_t kSlots = capacity::kDepthRingSlots;

  /// Allocates kSlots buffers of width*height values (the only allocation).
  DepthFrameRing(std::uint32_t width, std::uint32_t height);
  DepthFrameRing(const DepthFrameRing&) = delete;
  DepthFrameRing& operator=(const DepthFrameRing&) = delete;

  std::uint32_t width() const noexcept { return width_; }
  std::uint32_t height() const noexcept { return height_; }

  // ---- producer ----
  /// A slot to fill, or -1 when every slot is held by the consumer or being filled.
  int acquire() noexcept;
  std::span<std::uint16_t> pixels(int slot) noexcept;
  /// Makes a filled slot ready. `meta` gives everything but raw/width/height/slot.
  void publish(int slot, const DepthFrame& meta) noexcept;
  /// Gives a slot back unfilled (the frame was abandoned).
  void abandon(int slot) noexcept;
  /// Wakes the consumer with `e` (e.g. Errc::no_device) until clear_error().
  void set_error(Errc e) noexcept;
  void clear_error() noexcept;

  // ---- consumer ----
  /// The oldest ready frame, waiting at most timeout_ms (real time).
  /// \return the frame (now held), Errc::timeout, or the error set by set_error().
  Result<DepthFrame> wait(int timeout_ms) noexcept;
  /// The oldest ready frame if there is one, without waiting. \return Errc::timeout if none.
  Result<DepthFrame> try_take() noexcept;
  void release(std::uint8_t slot) noexcept;

  /// Every slot that is not held back to free (held ones stay valid until released);
  /// error cleared.
  void reset() noexcept;
  std::uint64_t overwritten() const noexcept;
  std::size_t held() const noexcept;

 private:
  enum class SlotState : std::uint8_t { free, filling, ready, held };
  struct Slot {
    SlotState state = SlotState::free;
    std::uint64_t order = 0;  // publish order, to take the oldest
    DepthFrame meta;
  };
  Result<DepthFrame> take_locked() noexcept;

  std::uint32_t width_, height_;
  std::unique_ptr<std::uint16_t[]> storage_;
  Slot slots_[kSlots];
  std::uint64_t next_order_ = 0;
  std::uint64_t overwritten_ = 0;
  Errc error_ = Errc::ok;
  mutable std::mutex mutex_;
  std::condition_variable cv_;
};

}  // namespace sqpose::hal
