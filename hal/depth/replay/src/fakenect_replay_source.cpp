// SPDX-License-Identifier: BSD-3-Clause
#include "sqpose/hal/fakenect_replay_source.hpp"

#include <cmath>
#include <cstdio>
#include <cstdlib>
#include <cstring>

#include "sqpose/hal/depth_convert.hpp"
#include "sqpose/hal/kinect_protocol.hpp"

namespace sqpose::hal {

namespace {

constexpr char kHeader[] = "P5 640 480 65535\n";
constexpr std::size_t kHeaderBytes = sizeof kHeader - 1;
constexpr std::size_t kDataBytes = capacity::kDepthPixels * 2;

// "d-1483969349.177955-1349758830.pgm" -> wall seconds and device ticks.
bool parse_depth_name(const std::string& name, double& wall_s, std::uint32_t& ticks) {
  if (name.size() < 6 || name.compare(0, 2, "d-") != 0) return false;
  const char* p = name.c_str() + 2;
  char* end = nullptr;
  wall_s = std::strtod(p, &end);
  if (end == p || *end != '-') return false;
  p = end + 1;
  const unsigned long long t = std::strtoull(p, &end, 10);
  if (end == p || std::strcmp(end, ".pgm") != 0 || t > 0xFFFFFFFFull) return false;
  ticks = static_cast<std::uint32_t>(t);
  return true;
}

}  // namespace

FakenectReplaySource::FakenectReplaySource(Options options, const Clock& clock)
    : PlaybackSource(kinect::fallback_calibration(), clock), options_(std::move(options)) {}

Status FakenectReplaySource::open() {
  entries_.clear();
  const std::string index = options_.directory + "/" + options_.index_name;
  std::FILE* f = std::fopen(index.c_str(), "r");
  if (!f) return Status(Error{Errc::not_found, errno, "fakenect index file not found"});
  char line[512];
  while (std::fgets(line, sizeof line, f)) {
    std::string name(line);
    while (!name.empty() && (name.back() == '\n' || name.back() == '\r' || name.back() == ' ')) {
      name.pop_back();
    }
    Entry e;
    if (!parse_depth_name(name, e.wall_s, e.ticks)) continue;  // accel, rgb, junk
    e.path = options_.directory + "/" + name;
    entries_.push_back(std::move(e));
  }
  std::fclose(f);
  if (entries_.empty()) return Status(Errc::invalid_argument, "fakenect index lists no depth frame");
  scratch_.assign(kHeaderBytes + kDataBytes + 1, 0);
  return Status();
}

Status FakenectReplaySource::start() {
  if (entries_.empty()) {
    Status s = open();
    if (!s.ok()) return s;
  }
  begin();
  next_ = 0;
  have_last_ticks_ = false;
  start_wall_s_ = entries_.front().wall_s;
  return Status();
}

Result<std::size_t> FakenectReplaySource::read_depth_file(const char* path,
                                                          std::span<std::uint16_t> out,
                                                          std::span<std::uint8_t> scratch) {
  SQPOSE_ASSERT(out.size() == capacity::kDepthPixels && scratch.size() > kHeaderBytes + kDataBytes);
  std::FILE* f = std::fopen(path, "rb");
  if (!f) return unexpected(Error{Errc::not_found, errno, "fakenect depth file missing"});
  const std::size_t n = std::fread(scratch.data(), 1, scratch.size(), f);
  std::fclose(f);
  if (n < kHeaderBytes || std::memcmp(scratch.data(), kHeader, kHeaderBytes) != 0) {
    return unexpected(Errc::invalid_argument, "not a fakenect 640x480 depth file");
  }
  if (n != kHeaderBytes + kDataBytes) {
    return unexpected(Errc::invalid_argument, "fakenect depth file has the wrong size");
  }
  std::size_t clamped = 0;
  const std::uint8_t* p = scratch.data() + kHeaderBytes;
  for (std::size_t i = 0; i < out.size(); ++i) {
    std::uint16_t v = static_cast<std::uint16_t>(p[2 * i] | (p[2 * i + 1] << 8));  // little-endian
    if (v > kRawDepthInvalid) {
      v = kRawDepthInvalid;
      ++clamped;
    }
    out[i] = v;
  }
  return clamped;
}

Result<DepthFrame> FakenectReplaySource::next_frame(int timeout_ms) {
  if (Status s = check_playing("recording ended", "replay not started"); !s) return unexpected(s.error());
  for (;;) {
    if (next_ >= entries_.size()) {
      if (!options_.loop) return end("recording ended");
      next_ = 0;
      have_last_ticks_ = false;
      start_ns_ = clock_.now_ns();
    }
    const Entry& e = entries_[next_];
    if (options_.pacing == Pacing::recorded_rate) {
      const MonoNs due = start_ns_ + std::llround((e.wall_s - start_wall_s_) * 1e9);
      if (Status s = wait_until(due, timeout_ms, "next recorded frame is not due yet"); !s) {
        return unexpected(s.error());
      }
    }
    ++next_;

    // Device-clock gaps are frames the recorder never got.
    if (have_last_ticks_) drop(kinect::frames_missing(static_cast<std::uint32_t>(e.ticks - last_ticks_)));
    have_last_ticks_ = true;
    last_ticks_ = e.ticks;

    const int slot = ring_.acquire();
    if (slot < 0) {
      drop(1);
      return unexpected(Errc::busy, kEverySlotHeld);
    }
    auto read = read_depth_file(e.path.c_str(), ring_.pixels(slot), scratch_);
    if (!read) {
      ring_.abandon(slot);
      drop(1);
      // A listed file that is absent (recordings are often trimmed) is a dropped frame;
      // one that is present but malformed is reported.
      if (read.error().code == Errc::not_found) continue;
      return unexpected(read.error());
    }
    DepthFrame meta;
    meta.host_ns = clock_.now_ns();
    meta.device_ticks = e.ticks;
    return deliver(slot, meta);
  }
}

}  // namespace sqpose::hal
