// SPDX-License-Identifier: BSD-3-Clause
#include "sqpose/hal/scripted_depth_source.hpp"

#include <algorithm>

namespace sqpose::hal {

namespace {
// The Kinect's device clock: 60 MHz, 2 002 155 ticks a frame (hal/depth/kinect).
constexpr std::uint64_t kTicksPerFrame = 2'002'155;
}  // namespace

ScriptedDepthSource::ScriptedDepthSource(const DepthCalibration& calibration, const Clock& clock,
                                         MonoNs frame_period_ns, bool loop)
    : calibration_(calibration),
      clock_(clock),
      period_ns_(frame_period_ns),
      loop_(loop),
      ring_(capacity::kDepthWidth, capacity::kDepthHeight) {}

Status ScriptedDepthSource::add_frame(std::span<const std::uint16_t> raw, std::uint32_t lost_packets) {
  if (raw.size() != capacity::kDepthPixels) {
    return Status(Errc::invalid_argument, "a depth frame is 640x480 raw values");
  }
  frames_.push_back({std::vector<std::uint16_t>(raw.begin(), raw.end()), lost_packets});
  return Status();
}

Status ScriptedDepthSource::start() {
  if (!plugged_) return Status(Errc::no_device, "depth sensor unplugged");
  ring_.reset();
  next_ = 0;
  sequence_ = 0;
  start_ns_ = clock_.now_ns();
  state_ = SourceState::streaming;
  return Status();
}

void ScriptedDepthSource::stop() noexcept {
  ring_.reset();
  state_ = SourceState::stopped;
}

DepthStats ScriptedDepthSource::stats() const noexcept {
  DepthStats s = stats_;
  s.frames_overwritten = ring_.overwritten();
  return s;
}

Result<DepthFrame> ScriptedDepthSource::next_frame(int /*timeout_ms*/) {
  if (state_ == SourceState::stopped || state_ == SourceState::ended) {
    return unexpected(Errc::unavailable, state_ == SourceState::ended ? "script ended" : "not started");
  }
  if (!plugged_) {
    if (state_ != SourceState::disconnected) ++stats_.disconnects;
    state_ = SourceState::disconnected;
    return unexpected(Errc::no_device, "depth sensor unplugged");
  }
  state_ = SourceState::streaming;
  const int slot = ring_.acquire();
  if (slot < 0) return unexpected(Errc::busy, "every frame slot is held; release frames");
  std::uint32_t dropped = 0;
  for (; drop_next_ > 0; --drop_next_) {
    ++dropped;
    ++sequence_;
    ++next_;
  }
  if (next_ >= frames_.size()) {
    if (!loop_ || frames_.empty()) {
      ring_.abandon(slot);
      state_ = SourceState::ended;
      return unexpected(Errc::unavailable, "script ended");
    }
    next_ %= frames_.size();
  }
  const Scripted& s = frames_[next_++];
  std::copy(s.raw.begin(), s.raw.end(), ring_.pixels(slot).begin());
  DepthFrame meta;
  meta.sequence = sequence_;
  meta.host_ns = start_ns_ + static_cast<MonoNs>(sequence_) * period_ns_;
  meta.device_ticks = 1 + sequence_ * kTicksPerFrame;
  meta.lost_packets = s.lost_packets;
  meta.dropped_before = dropped;
  ++sequence_;
  ring_.publish(slot, meta);
  ++stats_.frames;
  stats_.frames_dropped += dropped;
  stats_.packets_lost += s.lost_packets;
  if (s.lost_packets) ++stats_.frames_incomplete;
  return ring_.try_take();
}

}  // namespace sqpose::hal
