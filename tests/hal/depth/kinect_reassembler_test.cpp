// SPDX-License-Identifier: BSD-3-Clause
// The Kinect depth reassembler fed synthetic packet streams: in order, lost, duplicated,
// reordered, truncated, garbage, and a seeded fuzz. The streams are built from known
// frames, so every delivered pixel is checked against what was sent.
#include "sqpose/hal/kinect_reassembler.hpp"

#include <algorithm>
#include <cstdlib>
#include <memory>
#include <random>

#include <gtest/gtest.h>

#include "kinect_stream.hpp"
#include "sqpose/hal/depth_source.hpp"

namespace sqpose::hal::kinect {
namespace {

using test::Packet;

struct Delivered {
  std::vector<std::uint16_t> pixels;
  AssembledFrame info;
};

class Collect final : public FrameSink {
 public:
  void on_frame(const AssembledFrame& f) noexcept override {
    Delivered d;
    d.pixels.resize(capacity::kDepthPixels);
    unpack_11bit(f.packed, d.pixels);
    d.info = f;
    d.info.packed = {};
    frames.push_back(std::move(d));
  }
  std::vector<Delivered> frames;
};

class Reassembler : public ::testing::Test {
 protected:
  Reassembler() : r(std::make_unique<DepthReassembler>(sink)) {}
  void feed(const std::vector<Packet>& ps) {
    for (const Packet& p : ps) r->push(p);
  }
  std::vector<Packet> frame(std::uint32_t k, std::uint32_t ts) {
    return test::frame_packets(test::pattern_frame(k), seq, ts);
  }
  Collect sink;
  std::unique_ptr<DepthReassembler> r;
  std::uint8_t seq = 200;  // frames cross the 8-bit wrap
};

TEST_F(Reassembler, InOrderFramesArriveExactly) {
  for (std::uint32_t k = 0; k < 3; ++k) feed(frame(k, 1000 + k));
  ASSERT_EQ(sink.frames.size(), 3u);
  for (std::uint32_t k = 0; k < 3; ++k) {
    EXPECT_EQ(sink.frames[k].pixels, test::pattern_frame(k));
    EXPECT_EQ(sink.frames[k].info.lost_packets, 0u);
    EXPECT_EQ(sink.frames[k].info.short_packets, 0u);
    EXPECT_EQ(sink.frames[k].info.received_packets, kDepthPacketsPerFrame);
    EXPECT_EQ(sink.frames[k].info.timestamp, 1000 + k);
  }
  EXPECT_EQ(r->stats().frames_incomplete, 0u);
  EXPECT_EQ(r->stats().garbage + r->stats().duplicates + r->stats().resyncs, 0u);
}

TEST_F(Reassembler, LostPacketLeavesInvalidPixelsNotStaleOnes) {
  feed(frame(0, 1));  // frame 0 fills the buffer; its bytes must not leak into frame 1
  auto f1 = frame(1, 2);
  f1.erase(f1.begin() + 100);
  feed(f1);
  ASSERT_EQ(sink.frames.size(), 2u);
  const Delivered& d = sink.frames[1];
  EXPECT_EQ(d.info.lost_packets, 1u);
  const auto hole = test::pixels_inside_packet(100, kDepthPayloadBytes);
  const auto want = test::pattern_frame(1);
  for (std::size_t i = 0; i < want.size(); ++i) {
    if (i >= hole.first && i < hole.last) {
      ASSERT_EQ(d.pixels[i], kRawDepthInvalid) << i;
    } else if (i + 1 < hole.first || i > hole.last) {
      ASSERT_EQ(d.pixels[i], want[i]) << i;
    }
  }
  EXPECT_EQ(r->stats().lost, 1u);
}

TEST_F(Reassembler, LostEndOfFrameCompletesItWhenTheNextStarts) {
  auto f0 = frame(0, 10);
  f0.pop_back();
  feed(f0);
  EXPECT_TRUE(sink.frames.empty());
  feed(frame(1, 20));
  ASSERT_EQ(sink.frames.size(), 2u);
  EXPECT_EQ(sink.frames[0].info.lost_packets, 1u);
  EXPECT_EQ(sink.frames[0].info.timestamp, 10u);  // from its first packet
  EXPECT_EQ(sink.frames[1].info.lost_packets, 0u);
  EXPECT_EQ(sink.frames[1].pixels, test::pattern_frame(1));
}

TEST_F(Reassembler, LostStartOfFrameKeepsTheRest) {
  feed(frame(0, 1));
  auto f1 = frame(1, 2);
  f1.erase(f1.begin());
  feed(f1);
  ASSERT_EQ(sink.frames.size(), 2u);
  EXPECT_EQ(sink.frames[1].info.lost_packets, 1u);
  EXPECT_EQ(sink.frames[1].pixels[0], kRawDepthInvalid);
  EXPECT_EQ(sink.frames.back().pixels.back(), test::pattern_frame(1).back());
}

TEST_F(Reassembler, LossAcrossTheFrameBoundaryIsSplitBetweenBothFrames) {
  auto f0 = frame(0, 1);
  auto f1 = frame(1, 2);
  f0.erase(f0.end() - 2, f0.end());  // last two of frame 0
  f1.erase(f1.begin(), f1.begin() + 2);  // first two of frame 1
  feed(f0);
  feed(f1);
  ASSERT_EQ(sink.frames.size(), 2u);
  EXPECT_EQ(sink.frames[0].info.lost_packets, 2u);
  EXPECT_EQ(sink.frames[1].info.lost_packets, 2u);
  EXPECT_EQ(sink.frames[0].info.lost_packets + sink.frames[0].info.received_packets,
            kDepthPacketsPerFrame);
}

TEST_F(Reassembler, DuplicatesAreIgnored) {
  auto f = frame(0, 1);
  f.insert(f.begin() + 31, f[30]);
  f.insert(f.end(), f.back());  // a repeat after the end of frame too
  feed(f);
  ASSERT_EQ(sink.frames.size(), 1u);
  EXPECT_EQ(sink.frames[0].pixels, test::pattern_frame(0));
  EXPECT_EQ(sink.frames[0].info.lost_packets, 0u);
  EXPECT_EQ(r->stats().duplicates, 2u);
}

TEST_F(Reassembler, ReorderedPacketIsPutBackInItsHole) {
  auto f = frame(0, 1);
  std::swap(f[50], f[51]);
  std::swap(f[120], f[122]);
  feed(f);
  ASSERT_EQ(sink.frames.size(), 1u);
  EXPECT_EQ(sink.frames[0].pixels, test::pattern_frame(0));
  EXPECT_EQ(sink.frames[0].info.lost_packets, 0u);
  EXPECT_EQ(r->stats().recovered, 3u);  // 50; then 120 and 121 behind 122
  EXPECT_EQ(r->stats().lost, 0u);
}

TEST_F(Reassembler, TruncatedPacketKeepsItsBytesAndMarksTheTail) {
  auto f = frame(0, 1);
  f[10].resize(kPacketHeaderBytes + 100);
  feed(f);
  ASSERT_EQ(sink.frames.size(), 1u);
  const Delivered& d = sink.frames[0];
  EXPECT_EQ(d.info.short_packets, 1u);
  EXPECT_EQ(d.info.lost_packets, 0u);
  const auto kept = test::pixels_inside_packet(10, 100);
  const auto full = test::pixels_inside_packet(10, kDepthPayloadBytes);
  const auto want = test::pattern_frame(0);
  for (std::size_t i = kept.first; i < kept.last; ++i) ASSERT_EQ(d.pixels[i], want[i]);
  for (std::size_t i = kept.last + 1; i < full.last; ++i) ASSERT_EQ(d.pixels[i], kRawDepthInvalid);
}

TEST_F(Reassembler, OverlongPacketIsAHole) {
  auto f = frame(0, 1);
  f[20].resize(f[20].size() + 40, 0x00);
  feed(f);
  ASSERT_EQ(sink.frames.size(), 1u);
  EXPECT_EQ(sink.frames[0].info.lost_packets, 1u);
  EXPECT_EQ(r->stats().garbage, 1u);
}

TEST_F(Reassembler, GarbageHeadersAreDroppedWithoutHarm) {
  auto f = frame(0, 1);
  std::vector<Packet> g;
  for (std::size_t i = 0; i < f.size(); ++i) {
    g.push_back(f[i]);
    if (i % 40 == 7) {
      Packet bad_magic = f[i];
      bad_magic[0] = 'X';
      Packet video = f[i];
      video[3] = 0x82;  // a video middle packet
      Packet bad_kind = f[i];
      bad_kind[3] = 0x73;
      g.push_back(bad_magic);
      g.push_back(video);
      g.push_back(bad_kind);
      g.push_back(Packet(5, 0x52));  // shorter than a header
      g.push_back(Packet{});         // an empty iso packet
    }
  }
  feed(g);
  ASSERT_EQ(sink.frames.size(), 1u);
  EXPECT_EQ(sink.frames[0].pixels, test::pattern_frame(0));
  EXPECT_EQ(r->stats().garbage, 4u * 6u);  // after packets 7, 47, ..., 207
  EXPECT_EQ(r->stats().ignored_empty, 6u);
}

TEST_F(Reassembler, StreamJoinedMidFrameWaitsForAStart) {
  auto f0 = frame(0, 1);
  feed(std::vector<Packet>(f0.begin() + 100, f0.end()));
  EXPECT_TRUE(sink.frames.empty());
  EXPECT_EQ(r->stats().unsynced, kDepthPacketsPerFrame - 100);
  feed(frame(1, 2));
  ASSERT_EQ(sink.frames.size(), 1u);
  EXPECT_EQ(sink.frames[0].pixels, test::pattern_frame(1));
}

TEST_F(Reassembler, LongGapAbandonsTheFrame) {
  auto f0 = frame(0, 1);
  f0.erase(f0.begin() + 60, f0.begin() + 70);  // 10 packets: beyond the 5 we bridge
  feed(f0);
  feed(frame(1, 2));
  ASSERT_EQ(sink.frames.size(), 1u);
  EXPECT_EQ(sink.frames[0].pixels, test::pattern_frame(1));
  EXPECT_EQ(r->stats().resyncs, 1u);
  EXPECT_EQ(r->stats().lost, 0u);  // abandoned holes are not counted as frame loss
}

TEST_F(Reassembler, StartInTheMiddleRestartsImmediately) {
  auto f0 = frame(0, 1);
  f0.resize(100);
  // The device restarted its stream: a start of frame with a continuing sequence.
  std::uint8_t s = static_cast<std::uint8_t>(seq - kDepthPacketsPerFrame + 100);
  auto f1 = test::frame_packets(test::pattern_frame(1), s, 2);
  feed(f0);
  feed(f1);
  ASSERT_EQ(sink.frames.size(), 1u);
  EXPECT_EQ(sink.frames[0].pixels, test::pattern_frame(1));
  EXPECT_EQ(r->stats().resyncs, 1u);
}

TEST_F(Reassembler, FuzzNeverMakesUpAFrame) {
  // Seeded mutations of a 40-frame stream. Invariants: no crash; every delivered frame
  // accounts for all of its packets; a frame delivered complete is exactly one of the
  // frames that was sent (loss, repeats and local reordering never splice frames).
  // SQPOSE_FUZZ_FRAMES=N runs a longer fuzz (default 40 frames, about a second).
  const char* env = std::getenv("SQPOSE_FUZZ_FRAMES");
  const std::uint32_t frames = env ? static_cast<std::uint32_t>(std::strtoul(env, nullptr, 10)) : 40;
  const char* seed_env = std::getenv("SQPOSE_FUZZ_SEED");
  std::mt19937 rng(seed_env ? static_cast<std::uint32_t>(std::strtoul(seed_env, nullptr, 10)) : 12345u);
  std::vector<std::vector<std::uint16_t>> sent;
  std::vector<Packet> stream;
  for (std::uint32_t k = 0; k < frames; ++k) {
    sent.push_back(test::pattern_frame(k % 64));
    auto f = test::frame_packets(sent.back(), seq, k);
    stream.insert(stream.end(), f.begin(), f.end());
  }
  std::vector<Packet> mutated;
  std::uniform_int_distribution<int> pick(0, 999);
  for (std::size_t i = 0; i < stream.size(); ++i) {
    // Every third frame goes through clean, so complete frames exist to be checked.
    const bool clean = (i / kDepthPacketsPerFrame) % 3 == 0;
    const int m = clean ? 999 : pick(rng);
    if (m < 8) continue;                                            // lost
    if (m < 14) { mutated.push_back(stream[i]); }                   // duplicated
    if (m < 20 && i + 1 < stream.size()) { std::swap(stream[i], stream[i + 1]); }  // reordered
    if (m >= 20 && m < 23) {                                        // garbage bytes
      Packet g(static_cast<std::size_t>(pick(rng) % 2000));
      for (auto& b : g) b = static_cast<std::uint8_t>(rng());
      mutated.push_back(g);
    }
    if (m >= 23 && m < 26) {                                        // truncated
      Packet t = stream[i];
      t.resize(static_cast<std::size_t>(pick(rng)) % t.size());
      mutated.push_back(t);
      continue;
    }
    mutated.push_back(stream[i]);
  }
  feed(mutated);
  ASSERT_GT(sink.frames.size(), frames / 4);
  std::size_t complete = 0;
  for (const Delivered& d : sink.frames) {
    EXPECT_EQ(d.info.received_packets + d.info.lost_packets, kDepthPacketsPerFrame);
    if (d.info.lost_packets == 0 && d.info.short_packets == 0) {
      ++complete;
      EXPECT_TRUE(std::find(sent.begin(), sent.end(), d.pixels) != sent.end());
    }
    for (std::uint16_t p : d.pixels) ASSERT_LE(p, kRawDepthInvalid);
  }
  EXPECT_GT(complete, 0u);
}

}  // namespace
}  // namespace sqpose::hal::kinect
