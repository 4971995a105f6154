// SPDX-License-Identifier: BSD-3-Clause
#include "sqpose/hal/playback_source.hpp"

namespace sqpose::hal {

PlaybackSource::PlaybackSource(const DepthCalibration& calibration, const Clock& clock)
    : clock_(clock), ring_(capacity::kDepthWidth, capacity::kDepthHeight), calibration_(calibration) {}

void PlaybackSource::stop() noexcept {
  ring_.reset();
  state_ = SourceState::stopped;
}

DepthStats PlaybackSource::stats() const noexcept {
  DepthStats s = stats_;
  s.frames_overwritten = ring_.overwritten();
  return s;
}

void PlaybackSource::begin() noexcept {
  ring_.reset();
  sequence_ = 0;
  pending_dropped_ = 0;
  start_ns_ = clock_.now_ns();
  state_ = SourceState::streaming;
}

Status PlaybackSource::check_playing(const char* ended, const char* stopped) const noexcept {
  if (state_ == SourceState::ended) return Status(Errc::unavailable, ended);
  if (state_ == SourceState::stopped) return Status(Errc::unavailable, stopped);
  return Status();
}

Unexpected<Error> PlaybackSource::end(const char* why) noexcept {
  state_ = SourceState::ended;
  return unexpected(Errc::unavailable, why);
}

Status PlaybackSource::wait_until(MonoNs due, int timeout_ms, const char* not_due) const noexcept {
  const MonoNs wait = due - clock_.now_ns();
  const MonoNs budget = MonoNs{timeout_ms < 0 ? 0 : timeout_ms} * kNsPerMs;
  if (wait > budget) {
    clock_.sleep_ns(budget);
    return Status(Errc::timeout, not_due);
  }
  clock_.sleep_ns(wait);
  return Status();
}

void PlaybackSource::skip(std::uint32_t n) noexcept {
  sequence_ += n;
  pending_dropped_ += n;
}

void PlaybackSource::drop(std::uint32_t n) noexcept {
  skip(n);
  stats_.frames_dropped += n;
}

Result<DepthFrame> PlaybackSource::deliver(int slot, DepthFrame meta) noexcept {
  meta.sequence = sequence_++;
  meta.dropped_before = pending_dropped_;
  pending_dropped_ = 0;
  ring_.publish(slot, meta);
  ++stats_.frames;
  return ring_.try_take();
}

}  // namespace sqpose::hal
