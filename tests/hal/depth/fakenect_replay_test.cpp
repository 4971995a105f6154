// SPDX-License-Identifier: BSD-3-Clause
// FakenectReplaySource on a recording written by the test (exact values, a missing file,
// a malformed file, a clock gap, an accel entry) and on the real shared recording.
#include "sqpose/hal/fakenect_replay_source.hpp"

#include <stdlib.h>
#include <unistd.h>

#include <cmath>
#include <cstdio>
#include <filesystem>
#include <string>
#include <vector>

#include <gtest/gtest.h>

#include "sqpose/hal/kinect_protocol.hpp"

namespace sqpose::hal {
namespace {

namespace fs = std::filesystem;
constexpr std::uint32_t kP = kinect::kDepthFramePeriodTicks;

std::uint16_t value_at(std::size_t i, std::uint32_t k) {
  return static_cast<std::uint16_t>((i * 3 + k * 17) % 2047);
}

void write_depth(const fs::path& p, std::uint32_t k, bool truncated = false) {
  std::FILE* f = std::fopen(p.c_str(), "wb");
  ASSERT_NE(f, nullptr);
  std::fputs("P5 640 480 65535\n", f);
  const std::size_t n = truncated ? 1000 : capacity::kDepthPixels;
  for (std::size_t i = 0; i < n; ++i) {
    std::uint16_t v = value_at(i, k);
    if (i == 0) v = 0x0102;          // little-endian on disk: reads 258, not 513
    if (i == 1 && k == 0) v = 0xFFFF;  // out of range: clamped to invalid
    const unsigned char b[2] = {static_cast<unsigned char>(v), static_cast<unsigned char>(v >> 8)};
    std::fwrite(b, 1, 2, f);
  }
  std::fclose(f);
}

class FakenectReplay : public ::testing::Test {
 protected:
  void SetUp() override {
    char tmpl[] = "/tmp/sqpose-fakenect-XXXXXX";
    ASSERT_NE(::mkdtemp(tmpl), nullptr);
    dir = tmpl;
    const std::uint32_t t0 = 1000;
    names = {"d-100.000000-" + std::to_string(t0) + ".pgm",
             "a-100.010000-" + std::to_string(t0) + ".dump",
             "d-100.033367-" + std::to_string(t0 + kP) + ".pgm",
             "d-100.066733-" + std::to_string(t0 + 2 * kP) + ".pgm",  // absent
             "d-100.100100-" + std::to_string(t0 + 3 * kP) + ".pgm",  // truncated
             "d-100.166833-" + std::to_string(t0 + 5 * kP) + ".pgm"};  // one frame gap before
    write_depth(dir / names[0], 0);
    write_depth(dir / names[2], 1);
    write_depth(dir / names[4], 3, true);
    write_depth(dir / names[5], 5);
    std::FILE* idx = std::fopen((dir / "INDEX.txt").c_str(), "w");
    for (const auto& n : names) std::fprintf(idx, "%s\n", n.c_str());
    std::fclose(idx);
  }
  void TearDown() override { fs::remove_all(dir); }

  FakenectReplaySource::Options options() {
    FakenectReplaySource::Options o;
    o.directory = dir.string();
    return o;
  }
  fs::path dir;
  std::vector<std::string> names;
};

TEST_F(FakenectReplay, PlaysFramesExactlyAndCountsWhatIsMissing) {
  FakenectReplaySource src(options());
  ASSERT_TRUE(src.open().ok());
  EXPECT_EQ(src.depth_entries(), 5u);  // the accel entry is not a depth frame
  EXPECT_EQ(src.next_frame(0).error().code, Errc::unavailable);  // not started
  ASSERT_TRUE(src.start().ok());

  auto f0 = src.next_frame(0);
  ASSERT_TRUE(f0.has_value());
  EXPECT_EQ(f0->sequence, 0u);
  EXPECT_EQ(f0->raw[0], 258);
  EXPECT_EQ(f0->raw[1], kRawDepthInvalid);
  EXPECT_EQ(f0->raw[12345], value_at(12345, 0));
  EXPECT_EQ(f0->width, 640u);
  EXPECT_TRUE(f0->complete());
  src.release(*f0);

  auto f1 = src.next_frame(0);
  ASSERT_TRUE(f1.has_value());
  EXPECT_EQ(f1->sequence, 1u);
  EXPECT_EQ(f1->dropped_before, 0u);
  EXPECT_EQ(f1->raw[307199], value_at(307199, 1));
  src.release(*f1);

  // The absent file is skipped as dropped; the truncated one is reported.
  EXPECT_EQ(src.next_frame(0).error().code, Errc::invalid_argument);

  auto f5 = src.next_frame(0);
  ASSERT_TRUE(f5.has_value());
  EXPECT_EQ(f5->sequence, 5u);
  EXPECT_EQ(f5->dropped_before, 3u);  // absent + truncated + the clock gap
  src.release(*f5);

  EXPECT_EQ(src.next_frame(0).error().code, Errc::unavailable);
  EXPECT_EQ(src.state(), SourceState::ended);
  EXPECT_EQ(src.stats().frames, 3u);
  EXPECT_EQ(src.stats().frames_dropped, 3u);
}

TEST_F(FakenectReplay, HeldFramesAreNotOverwritten) {
  FakenectReplaySource src(options());
  ASSERT_TRUE(src.start().ok());
  auto a = src.next_frame(0);
  auto b = src.next_frame(0);
  ASSERT_TRUE(a.has_value() && b.has_value());
  EXPECT_NE(a->slot, b->slot);
  EXPECT_EQ(a->raw[5], value_at(5, 0));  // still frame 0 after frame 1 was read
}

TEST_F(FakenectReplay, RecordedRateHoldsFramesBackOnTheGivenClock) {
  ManualClock clock(1'000'000'000);
  auto o = options();
  o.pacing = FakenectReplaySource::Pacing::recorded_rate;
  FakenectReplaySource src(o, clock);
  ASSERT_TRUE(src.start().ok());
  auto f0 = src.next_frame(0);
  ASSERT_TRUE(f0.has_value());
  src.release(*f0);
  EXPECT_EQ(src.next_frame(10).error().code, Errc::timeout);  // due 33.4 ms after the first
  auto f1 = src.next_frame(30);
  ASSERT_TRUE(f1.has_value());
  EXPECT_EQ(f1->host_ns, 1'000'000'000 + 33'367'000);
}

TEST_F(FakenectReplay, LoopStartsOver) {
  auto o = options();
  o.loop = true;
  FakenectReplaySource src(o);
  ASSERT_TRUE(src.start().ok());
  int frames = 0;
  for (int i = 0; i < 10; ++i) {
    auto f = src.next_frame(0);
    if (f) {
      ++frames;
      src.release(*f);
    }
  }
  EXPECT_EQ(src.state(), SourceState::streaming);
  EXPECT_GE(frames, 6);
}

TEST_F(FakenectReplay, MissingIndexAndEmptyIndexAreClearErrors) {
  auto o = options();
  o.index_name = "NOPE.txt";
  EXPECT_EQ(FakenectReplaySource(o).open().code(), Errc::not_found);
  std::FILE* idx = std::fopen((dir / "EMPTY.txt").c_str(), "w");
  std::fputs("a-1.0-2.dump\ngarbage line\n", idx);
  std::fclose(idx);
  o.index_name = "EMPTY.txt";
  EXPECT_EQ(FakenectReplaySource(o).open().code(), Errc::invalid_argument);
}

// ---- the real recording in ../shared (skipped when absent) ----

fs::path shared_recording() { return fs::path(SQPOSE_SHARED_DATA) / "fakenect_openiss"; }

TEST(FakenectReplayRealData, PlaysTheSharedRecording) {
  const fs::path d = shared_recording();
  if (!fs::exists(d / "INDEX.subset.txt")) {
    GTEST_SKIP() << "real data not present: " << d << " (../shared/data/real is absent)";
  }
  FakenectReplaySource::Options o;
  o.directory = d.string();
  o.index_name = "INDEX.subset.txt";
  FakenectReplaySource src(o);
  ASSERT_TRUE(src.start().ok());
  std::vector<DepthFrame> frames;
  for (int i = 0; i < 3; ++i) {
    auto f = src.next_frame(0);
    ASSERT_TRUE(f.has_value()) << to_string(f.error().code);
    std::size_t valid = 0;
    float near = 100, far = 0;
    for (std::uint16_t v : f->raw) {
      ASSERT_LE(v, kRawDepthInvalid);
      const float z = src.calibration().to_metres(v);
      if (std::isfinite(z)) {
        ++valid;
        near = std::min(near, z);
        far = std::max(far, z);
      }
    }
    // A lab scene: most pixels measured, depths of a room.
    EXPECT_GT(valid, f->raw.size() / 2);
    EXPECT_GT(near, 0.3f);
    EXPECT_LT(far, 10.0f);
    frames.push_back(*f);
    src.release(*f);
  }
  // The recording's second frame comes 4 004 310 ticks after the first: one was dropped.
  EXPECT_EQ(frames[1].dropped_before, 1u);
  EXPECT_EQ(frames[2].dropped_before, 0u);
  EXPECT_EQ(src.next_frame(0).error().code, Errc::unavailable);
}

TEST(FakenectReplayRealData, FullIndexSkipsTheFilesThatWereNotKept) {
  const fs::path d = shared_recording();
  if (!fs::exists(d / "INDEX.txt")) {
    GTEST_SKIP() << "real data not present: " << d << " (../shared/data/real is absent)";
  }
  FakenectReplaySource::Options o;
  o.directory = d.string();
  FakenectReplaySource src(o);
  ASSERT_TRUE(src.start().ok());
  EXPECT_EQ(src.depth_entries(), 346u);
  int frames = 0;
  for (;;) {
    auto f = src.next_frame(0);
    if (!f) {
      ASSERT_EQ(f.error().code, Errc::unavailable);
      break;
    }
    ++frames;
    src.release(*f);
  }
  EXPECT_EQ(frames, 3);
  EXPECT_GE(src.stats().frames_dropped, 343u);
}

}  // namespace
}  // namespace sqpose::hal

// ---- the DepthSource contract on a looping synthetic recording ----
#include "depth_source_contract.hpp"

namespace sqpose::hal {
namespace {

class ReplayHarness {
 public:
  bool SetUp() {
    char tmpl[] = "/tmp/sqpose-fakenect-contract-XXXXXX";
    if (::mkdtemp(tmpl) == nullptr) return false;
    dir_ = tmpl;
    std::FILE* idx = std::fopen((dir_ / "INDEX.txt").c_str(), "w");
    for (std::uint32_t k = 0; k < 4; ++k) {
      const std::string name = "d-" + std::to_string(200 + k) + ".000000-" +
                               std::to_string(5000 + k * kP) + ".pgm";
      write_depth(dir_ / name, k);
      std::fprintf(idx, "%s\n", name.c_str());
    }
    std::fclose(idx);
    FakenectReplaySource::Options o;
    o.directory = dir_.string();
    o.loop = true;
    src_ = std::make_unique<FakenectReplaySource>(o);
    return true;
  }
  ~ReplayHarness() {
    if (!dir_.empty()) fs::remove_all(dir_);
  }
  DepthSource& source() { return *src_; }

 private:
  fs::path dir_;
  std::unique_ptr<FakenectReplaySource> src_;
};

}  // namespace

namespace test {
INSTANTIATE_TYPED_TEST_SUITE_P(FakenectReplay, DepthSourceContract, ReplayHarness);
}  // namespace test
}  // namespace sqpose::hal

// ---- the scripted mock: its own behaviour and the DepthSource contract ----
#include "sqpose/hal/depth_convert.hpp"
#include "sqpose/hal/scripted_depth_source.hpp"

namespace sqpose::hal {
namespace {

std::vector<std::uint16_t> flat(std::uint16_t v) { return std::vector<std::uint16_t>(capacity::kDepthPixels, v); }

TEST(ScriptedDepthSource, ServesItsScriptWithLossGapsAndUnplug) {
  ManualClock clock(7'000);
  ScriptedDepthSource src(kinect::fallback_calibration(), clock, 1000);
  EXPECT_EQ(src.add_frame(std::vector<std::uint16_t>(10)).code(), Errc::invalid_argument);
  for (std::uint16_t v : {100, 200, 300, 400}) ASSERT_TRUE(src.add_frame(flat(v), v == 200 ? 3 : 0).ok());
  ASSERT_TRUE(src.start().ok());
  auto a = src.next_frame(0);
  ASSERT_TRUE(a.has_value());
  EXPECT_EQ(a->raw[5], 100);
  EXPECT_EQ(a->host_ns, 7'000);
  src.release(*a);
  auto b = src.next_frame(0);
  ASSERT_TRUE(b.has_value());
  EXPECT_EQ(b->lost_packets, 3u);
  EXPECT_FALSE(b->complete());
  src.release(*b);
  src.drop_next(1);
  src.unplug();
  EXPECT_EQ(src.next_frame(0).error().code, Errc::no_device);
  EXPECT_EQ(src.state(), SourceState::disconnected);
  src.replug();
  auto d = src.next_frame(0);
  ASSERT_TRUE(d.has_value());
  EXPECT_EQ(d->raw[0], 400);  // 300 was dropped
  EXPECT_EQ(d->sequence, 3u);
  EXPECT_EQ(d->dropped_before, 1u);
  EXPECT_EQ(d->host_ns, 7'000 + 3 * 1000);
  src.release(*d);
  EXPECT_EQ(src.next_frame(0).error().code, Errc::unavailable);
  EXPECT_EQ(src.state(), SourceState::ended);
  const DepthStats s = src.stats();
  EXPECT_EQ(s.frames, 3u);
  EXPECT_EQ(s.frames_dropped, 1u);
  EXPECT_EQ(s.frames_incomplete, 1u);
  EXPECT_EQ(s.disconnects, 1u);
}

class ScriptedHarness {
 public:
  ScriptedHarness() : src_(kinect::fallback_calibration(), clock_, 33'366'667, true) {}
  bool SetUp() {
    for (std::uint32_t k = 0; k < 4; ++k) {
      std::vector<std::uint16_t> v(capacity::kDepthPixels);
      for (std::size_t i = 0; i < v.size(); ++i) v[i] = value_at(i, k);
      if (!src_.add_frame(v).ok()) return false;
    }
    return true;
  }
  DepthSource& source() { return src_; }

 private:
  ManualClock clock_;
  ScriptedDepthSource src_;
};

}  // namespace

namespace test {
INSTANTIATE_TYPED_TEST_SUITE_P(Scripted, DepthSourceContract, ScriptedHarness);
}  // namespace test
}  // namespace sqpose::hal
