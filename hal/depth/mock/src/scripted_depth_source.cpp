// SPDX-License-Identifier: BSD-3-Clause
#include "sqpose/hal/scripted_depth_source.hpp"

#include <algorithm>

namespace sqpose::hal {

namespace {
// The Kinect's device clock: 60 MHz, 2 002 155 ticks a frame (hal/depth/kinect_model).
constexpr std::uint64_t kTicksPerFrame = 2'002'155;
}  // namespace

ScriptedDepthSource::ScriptedDepthSource(const DepthCalibration& calibration, const Clock& clock,
                                         MonoNs frame_period_ns, bool loop)
    : PlaybackSource(calibration, clock), period_ns_(frame_period_ns), loop_(loop) {}

Status ScriptedDepthSource::add_frame(std::span<const std::uint16_t> raw, std::uint32_t lost_packets) {
  if (raw.size() != capacity::kDepthPixels) {
    return Status(Errc::invalid_argument, "a depth frame is 640x480 raw values");
  }
  frames_.push_back({std::vector<std::uint16_t>(raw.begin(), raw.end()), lost_packets});
  return Status();
}

Status ScriptedDepthSource::start() {
  if (!plugged_) return Status(Errc::no_device, "depth sensor unplugged");
  begin();
  next_ = 0;
  return Status();
}

Result<DepthFrame> ScriptedDepthSource::next_frame(int /*timeout_ms*/) {
  if (Status s = check_playing("script ended", "not started"); !s) return unexpected(s.error());
  if (!plugged_) {
    if (state_ != SourceState::disconnected) ++stats_.disconnects;
    state_ = SourceState::disconnected;
    return unexpected(Errc::no_device, "depth sensor unplugged");
  }
  state_ = SourceState::streaming;
  const int slot = ring_.acquire();
  if (slot < 0) return unexpected(Errc::busy, kEverySlotHeld);
  // The script's drops use up sequence numbers and frames; they are counted in the stats
  // with the frame that reports them.
  const std::uint32_t dropped = drop_next_;
  skip(dropped);
  next_ += dropped;
  drop_next_ = 0;
  if (next_ >= frames_.size()) {
    if (!loop_ || frames_.empty()) {
      ring_.abandon(slot);
      return end("script ended");
    }
    next_ %= frames_.size();
  }
  const Scripted& s = frames_[next_++];
  std::copy(s.raw.begin(), s.raw.end(), ring_.pixels(slot).begin());
  DepthFrame meta;
  meta.host_ns = start_ns_ + static_cast<MonoNs>(sequence()) * period_ns_;
  meta.device_ticks = 1 + sequence() * kTicksPerFrame;
  meta.lost_packets = s.lost_packets;
  stats_.frames_dropped += dropped;
  stats_.packets_lost += s.lost_packets;
  if (s.lost_packets) ++stats_.frames_incomplete;
  return deliver(slot, meta);
}

}  // namespace sqpose::hal
