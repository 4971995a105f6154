// SPDX-License-Identifier: BSD-3-Clause
#include "sqpose/hal/depth_frame_ring.hpp"

#include <chrono>

namespace sqpose::hal {

DepthFrameRing::DepthFrameRing(std::uint32_t width, std::uint32_t height)
    : width_(width),
      height_(height),
      storage_(new std::uint16_t[kSlots * std::size_t{width} * height]) {}

std::span<std::uint16_t> DepthFrameRing::pixels(int slot) noexcept {
  SQPOSE_ASSERT(slot >= 0 && static_cast<std::size_t>(slot) < kSlots);
  const std::size_t n = std::size_t{width_} * height_;
  return {storage_.get() + static_cast<std::size_t>(slot) * n, n};
}

int DepthFrameRing::acquire() noexcept {
  std::lock_guard lock(mutex_);
  for (std::size_t i = 0; i < kSlots; ++i) {
    if (slots_[i].state == SlotState::free) {
      slots_[i].state = SlotState::filling;
      return static_cast<int>(i);
    }
  }
  int oldest = -1;
  for (std::size_t i = 0; i < kSlots; ++i) {
    if (slots_[i].state == SlotState::ready &&
        (oldest < 0 || slots_[i].order < slots_[static_cast<std::size_t>(oldest)].order)) {
      oldest = static_cast<int>(i);
    }
  }
  if (oldest >= 0) {
    slots_[static_cast<std::size_t>(oldest)].state = SlotState::filling;
    ++overwritten_;
  }
  return oldest;
}

void DepthFrameRing::publish(int slot, const DepthFrame& meta) noexcept {
  {
    std::lock_guard lock(mutex_);
    Slot& s = slots_[static_cast<std::size_t>(slot)];
    SQPOSE_ASSERT(s.state == SlotState::filling);
    s.meta = meta;
    s.meta.width = width_;
    s.meta.height = height_;
    s.meta.slot = static_cast<std::uint8_t>(slot);
    s.meta.raw = pixels(slot);
    s.order = next_order_++;
    s.state = SlotState::ready;
  }
  cv_.notify_one();
}

void DepthFrameRing::abandon(int slot) noexcept {
  std::lock_guard lock(mutex_);
  Slot& s = slots_[static_cast<std::size_t>(slot)];
  if (s.state == SlotState::filling) s.state = SlotState::free;
}

void DepthFrameRing::set_error(Errc e) noexcept {
  {
    std::lock_guard lock(mutex_);
    error_ = e;
  }
  cv_.notify_all();
}

void DepthFrameRing::clear_error() noexcept {
  std::lock_guard lock(mutex_);
  error_ = Errc::ok;
}

Result<DepthFrame> DepthFrameRing::take_locked() noexcept {
  int oldest = -1;
  for (std::size_t i = 0; i < kSlots; ++i) {
    if (slots_[i].state == SlotState::ready &&
        (oldest < 0 || slots_[i].order < slots_[static_cast<std::size_t>(oldest)].order)) {
      oldest = static_cast<int>(i);
    }
  }
  if (oldest < 0) return unexpected(Errc::timeout, "no depth frame ready");
  Slot& s = slots_[static_cast<std::size_t>(oldest)];
  s.state = SlotState::held;
  return s.meta;
}

Result<DepthFrame> DepthFrameRing::try_take() noexcept {
  std::lock_guard lock(mutex_);
  return take_locked();
}

Result<DepthFrame> DepthFrameRing::wait(int timeout_ms) noexcept {
  std::unique_lock lock(mutex_);
  auto has_ready = [this] {
    if (error_ != Errc::ok) return true;
    for (const Slot& s : slots_) {
      if (s.state == SlotState::ready) return true;
    }
    return false;
  };
  cv_.wait_for(lock, std::chrono::milliseconds(timeout_ms < 0 ? 0 : timeout_ms), has_ready);
  // A ready frame still goes out before an error: nothing completed is lost.
  Result<DepthFrame> r = take_locked();
  if (!r.has_value() && error_ != Errc::ok) return unexpected(error_, "depth source failed");
  return r;
}

void DepthFrameRing::release(std::uint8_t slot) noexcept {
  std::lock_guard lock(mutex_);
  if (slot >= kSlots) return;
  if (slots_[slot].state == SlotState::held) slots_[slot].state = SlotState::free;
}

void DepthFrameRing::reset() noexcept {
  std::lock_guard lock(mutex_);
  // Held frames stay held: the consumer may still be reading them.
  for (Slot& s : slots_) {
    if (s.state != SlotState::held) s.state = SlotState::free;
  }
  error_ = Errc::ok;
}

std::uint64_t DepthFrameRing::overwritten() const noexcept {
  std::lock_guard lock(mutex_);
  return overwritten_;
}

std::size_t DepthFrameRing::held() const noexcept {
  std::lock_guard lock(mutex_);
  std::size_t n = 0;
  for (const Slot& s : slots_) n += s.state == SlotState::held;
  return n;
}

}  // namespace sqpose::hal
