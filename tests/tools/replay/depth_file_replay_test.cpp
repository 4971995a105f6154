// SPDX-License-Identifier: BSD-3-Clause
// DepthFileReplaySource on files the test writes (raw PGM, 16-bit PNG in mm and TUM x5000,
// organised PCD; malformed, missing, oversized and wrong-kind files), its pacing on a
// ManualClock, looping, a full ring, zero allocation per frame after preloading, the
// DepthSource contract, and the real files in ../shared/data/real (skipped when absent).
#include "sqpose/replay/depth_file_replay_source.hpp"

#include <png.h>
#include <stdlib.h>

#include <cmath>
#include <cstdio>
#include <filesystem>
#include <fstream>
#include <memory>
#include <string>
#include <vector>

#include <gtest/gtest.h>

#include "alloc_counter.hpp"
#include "sqpose/hal/depth_convert.hpp"
#include "sqpose/io/cloud_io.hpp"
#include "sqpose/io/image_io.hpp"
#include "status_assert.hpp"

namespace sqpose::hal {
namespace {

namespace fs = std::filesystem;
using Src = replay::DepthFileReplaySource;
constexpr std::uint32_t W = capacity::kDepthWidth, H = capacity::kDepthHeight;

std::uint16_t raw_at(std::size_t i, std::uint32_t k) {
  return static_cast<std::uint16_t>((i * 3 + k * 17) % 2047);
}

// A PGM as libfreenect writes it: 16-bit samples, little-endian despite the format.
void write_pgm(const fs::path& p, std::uint32_t w, std::uint32_t h, const std::vector<std::uint16_t>& v,
               bool little_endian = true) {
  std::ofstream f(p, std::ios::binary);
  f << "P5 " << w << " " << h << " 65535\n";
  for (std::uint16_t s : v) {
    const char b[2] = {static_cast<char>(little_endian ? s & 0xFF : s >> 8),
                       static_cast<char>(little_endian ? s >> 8 : s & 0xFF)};
    f.write(b, 2);
  }
}
std::vector<std::uint16_t> raw_frame(std::uint32_t k) {
  std::vector<std::uint16_t> v(std::size_t{W} * H);
  for (std::size_t i = 0; i < v.size(); ++i) v[i] = raw_at(i, k);
  return v;
}

// A 16-bit greyscale PNG via libpng's simplified API.
void write_png16(const fs::path& p, std::uint32_t w, std::uint32_t h, const std::vector<std::uint16_t>& s) {
  png_image img{};
  img.version = PNG_IMAGE_VERSION;
  img.width = w;
  img.height = h;
  img.format = PNG_FORMAT_LINEAR_Y;
  ASSERT_TRUE(png_image_write_to_file(&img, p.c_str(), 0, s.data(), 0, nullptr)) << img.message;
}

// An organised cloud seen through fx = fy = 525, c = (319.5, 239.5): a tilted plane
// z = 1 + 0.001 u m, every 7th point NaN.
constexpr float kF = 525.0f, kCx = 319.5f, kCy = 239.5f;
float plane_z(std::uint32_t u) { return 1.0f + 0.001f * static_cast<float>(u); }
void write_cloud(const fs::path& p, std::uint32_t w = W, std::uint32_t h = H) {
  io::Cloud c;
  c.width = w;
  c.height = h;
  c.points.resize(std::size_t{w} * h);
  for (std::uint32_t v = 0; v < h; ++v) {
    for (std::uint32_t u = 0; u < w; ++u) {
      const std::size_t i = std::size_t{v} * w + u;
      const float z = plane_z(u);
      c.points[i] = i % 7 == 3 ? Vec3f::Constant(std::nanf(""))
                               : Vec3f((u - kCx) * z / kF, (v - kCy) * z / kF, z);
    }
  }
  ASSERT_TRUE(sqpose::test::is_ok(io::write_pcd(p.string(), c, "binary")));
}

// Half the calibration's depth step around raw value r (the quantisation bound).
float half_step(const DepthCalibration& c, std::uint16_t r) {
  const float lo = r > 0 ? c.to_metres(static_cast<std::uint16_t>(r - 1)) : c.to_metres(r);
  const float hi = c.to_metres(static_cast<std::uint16_t>(r + 1));
  return 0.5f * std::max(c.to_metres(r) - lo, hi - c.to_metres(r)) + 1e-6f;
}

class DepthFiles : public ::testing::Test {
 protected:
  void SetUp() override {
    char tmpl[] = "/tmp/sqpose-depthfiles-XXXXXX";
    ASSERT_NE(::mkdtemp(tmpl), nullptr);
    dir = tmpl;
  }
  void TearDown() override { fs::remove_all(dir); }
  std::string file(const std::string& name) const { return (dir / name).string(); }
  // Three raw PGMs, frames 0, 1, 2.
  std::vector<std::string> pgms(int n = 3) {
    std::vector<std::string> v;
    for (int k = 0; k < n; ++k) {
      char name[16];  // (not "f" + to_string(k): g++ 12 warns falsely on that, -Wstringop-overflow)
      std::snprintf(name, sizeof name, "f%d.pgm", k);
      v.push_back(file(name));
      write_pgm(v.back(), W, H, raw_frame(static_cast<std::uint32_t>(k)));
    }
    return v;
  }
  fs::path dir;
};

TEST_F(DepthFiles, RawPgmsPlayExactlyAndInOrder) {
  Src::Options o;
  o.files = pgms();
  Src src(o);
  EXPECT_EQ(src.next_frame(0).error().code, Errc::unavailable);  // not started
  const Status started = src.start();
  ASSERT_TRUE(started.ok()) << started.message().c_str();
  for (std::uint32_t k = 0; k < 3; ++k) {
    auto f = src.next_frame(0);
    ASSERT_TRUE(f.has_value()) << message(f.error()).c_str();
    EXPECT_EQ(f->sequence, k);
    EXPECT_EQ(f->dropped_before, 0u);
    EXPECT_EQ(f->width, W);
    EXPECT_EQ(f->raw[0], raw_at(0, k));
    EXPECT_EQ(f->raw[12345], raw_at(12345, k));
    EXPECT_EQ(f->raw[307199], raw_at(307199, k));
    src.release(*f);
  }
  EXPECT_EQ(src.next_frame(0).error().code, Errc::unavailable);
  EXPECT_EQ(src.state(), SourceState::ended);
  EXPECT_EQ(src.stats().frames, 3u);
  EXPECT_EQ(src.intrinsics_origin(), Src::IntrinsicsOrigin::calibration);
  EXPECT_EQ(src.calibration().intrinsics.fx, kinect::fallback_calibration().intrinsics.fx);
}

TEST_F(DepthFiles, ADamagedPgmSampleIsNoReadingAndCounted) {
  // One sample beyond 11 bits in a libfreenect frame: the frame plays, that pixel is no
  // reading, and it counts as out of range (io::read_depth_pgm keeps the byte order).
  std::vector<std::uint16_t> v = raw_frame(0);
  v[777] = 0xFFFF;
  write_pgm(dir / "damaged.pgm", W, H, v);
  Src::Options o;
  o.files = {file("damaged.pgm")};
  Src src(o);
  const Status started = src.start();
  ASSERT_TRUE(started.ok()) << started.message().c_str();
  auto f = src.next_frame(0);
  ASSERT_TRUE(f.has_value()) << message(f.error()).c_str();
  EXPECT_EQ(f->raw[777], kRawDepthInvalid);
  EXPECT_EQ(f->raw[776], raw_at(776, 0));
  EXPECT_EQ(f->raw[778], raw_at(778, 0));
  EXPECT_EQ(src.pixels_out_of_range(), 1u);
  src.release(*f);
}

TEST_F(DepthFiles, MetricPngIsQuantisedToTheNearestRawValue) {
  std::vector<std::uint16_t> mm(std::size_t{W} * H);
  for (std::size_t i = 0; i < mm.size(); ++i) mm[i] = static_cast<std::uint16_t>(500 + i % 4000);
  mm[0] = 0;       // no reading
  mm[1] = 65000;   // 65 m: outside the table
  mm[2] = 100;     // 10 cm: closer than the table reaches
  write_png16(dir / "mm.png", W, H, mm);
  Src::Options o;
  o.files = {file("mm.png")};
  Src src(o);
  const Status started = src.start();
  ASSERT_TRUE(started.ok()) << started.message().c_str();
  auto f = src.next_frame(0);
  ASSERT_TRUE(f.has_value()) << message(f.error()).c_str();
  const DepthCalibration& c = src.calibration();
  EXPECT_EQ(f->raw[0], kRawDepthInvalid);
  EXPECT_EQ(f->raw[1], kRawDepthInvalid);
  EXPECT_EQ(f->raw[2], kRawDepthInvalid);
  EXPECT_EQ(src.pixels_out_of_range(), 2u);
  for (std::size_t i = 3; i < mm.size(); i += 37) {
    const float z = mm[i] / 1000.0f;
    ASSERT_LT(f->raw[i], kRawDepthInvalid) << i;
    ASSERT_LE(std::abs(c.to_metres(f->raw[i]) - z), half_step(c, f->raw[i])) << "pixel " << i << " z " << z;
  }
}

TEST_F(DepthFiles, TumScaleIsFiveThousandPerMetre) {
  std::vector<std::uint16_t> tum(std::size_t{W} * H, 5000);  // 1 m
  write_png16(dir / "tum.png", W, H, tum);
  Src::Options o;
  o.files = {file("tum.png")};
  o.png_units_per_metre = 5000;
  Src src(o);
  const Status started = src.start();
  ASSERT_TRUE(started.ok()) << started.message().c_str();
  auto f = src.next_frame(0);
  ASSERT_TRUE(f.has_value());
  EXPECT_NEAR(src.calibration().to_metres(f->raw[777]), 1.0f, half_step(src.calibration(), f->raw[777]));
  // Read as millimetres the same file would be 5 m.
  o.png_units_per_metre = 1000;
  Src mm(o);
  ASSERT_TRUE(mm.start().ok());
  auto g = mm.next_frame(0);
  ASSERT_TRUE(g.has_value());
  EXPECT_NEAR(mm.calibration().to_metres(g->raw[777]), 5.0f, half_step(mm.calibration(), g->raw[777]));
}

TEST_F(DepthFiles, OrganisedPcdGivesDepthAndIntrinsics) {
  write_cloud(dir / "c.pcd");
  Src::Options o;
  o.files = {file("c.pcd")};
  Src src(o);
  const Status started = src.start();
  ASSERT_TRUE(started.ok()) << started.message().c_str();
  EXPECT_EQ(src.intrinsics_origin(), Src::IntrinsicsOrigin::pcd_fit);
  const DepthIntrinsics& k = src.calibration().intrinsics;
  EXPECT_NEAR(k.fx, kF, 0.05f);
  EXPECT_NEAR(k.fy, kF, 0.05f);
  EXPECT_NEAR(k.cx, kCx, 0.05f);
  EXPECT_NEAR(k.cy, kCy, 0.05f);
  auto f = src.next_frame(0);
  ASSERT_TRUE(f.has_value());
  const DepthCalibration& c = src.calibration();
  for (std::size_t i = 0; i < f->raw.size(); i += 41) {
    if (i % 7 == 3) {
      ASSERT_EQ(f->raw[i], kRawDepthInvalid) << i;
      continue;
    }
    const float z = plane_z(static_cast<std::uint32_t>(i % W));
    ASSERT_LE(std::abs(c.to_metres(f->raw[i]) - z), half_step(c, f->raw[i])) << i;
  }
  EXPECT_EQ(src.pixels_out_of_range(), 0u);

  // The caller's intrinsics win over the file's.
  o.intrinsics = DepthIntrinsics{600, 601, 320, 240};
  Src given(o);
  ASSERT_TRUE(given.open().ok());
  EXPECT_EQ(given.intrinsics_origin(), Src::IntrinsicsOrigin::caller);
  EXPECT_EQ(given.calibration().intrinsics.fy, 601.0f);
}

TEST_F(DepthFiles, RateIsKeptOnTheGivenClockAcrossLoops) {
  ManualClock clock(5'000'000'000);
  Src::Options o;
  o.files = pgms(2);
  o.fps = 10;  // 100 ms a frame
  o.loop = true;
  Src src(o, clock);
  ASSERT_TRUE(src.start().ok());
  auto f0 = src.next_frame(0);
  ASSERT_TRUE(f0.has_value());
  EXPECT_EQ(f0->host_ns, 5'000'000'000);
  src.release(*f0);
  EXPECT_EQ(src.next_frame(40).error().code, Errc::timeout);  // due at +100 ms
  EXPECT_EQ(clock.now_ns(), 5'040'000'000);                    // the timeout was waited
  auto f1 = src.next_frame(100);
  ASSERT_TRUE(f1.has_value());
  EXPECT_EQ(f1->host_ns, 5'100'000'000);
  EXPECT_EQ(f1->raw[9], raw_at(9, 1));
  src.release(*f1);
  auto f2 = src.next_frame(1000);  // looped: file 0 again, due at +200 ms
  ASSERT_TRUE(f2.has_value());
  EXPECT_EQ(f2->host_ns, 5'200'000'000);
  EXPECT_EQ(f2->raw[9], raw_at(9, 0));
  EXPECT_EQ(f2->sequence, 2u);
  EXPECT_GT(f2->device_ticks, f1->device_ticks);
  src.release(*f2);
  // A late consumer gets the late frame at once, the schedule unchanged.
  clock.advance_ms(250);  // now +450 ms; frame 3 was due at +300
  auto f3 = src.next_frame(0);
  ASSERT_TRUE(f3.has_value());
  EXPECT_EQ(f3->host_ns, 5'450'000'000);
  src.release(*f3);
  auto f4 = src.next_frame(0);  // due at +400: also late, also at once
  ASSERT_TRUE(f4.has_value());
  EXPECT_EQ(f4->host_ns, 5'450'000'000);
  src.release(*f4);
  EXPECT_EQ(src.next_frame(49).error().code, Errc::timeout);  // frame 5 due at +500
  auto f5 = src.next_frame(50);
  ASSERT_TRUE(f5.has_value());
  EXPECT_EQ(f5->host_ns, 5'500'000'000);
  EXPECT_EQ(f5->sequence, 5u);
}

TEST_F(DepthFiles, AsFastAsAskedNeverWaits) {
  ManualClock clock(77);
  Src::Options o;
  o.files = pgms(2);
  o.loop = true;
  Src src(o, clock);
  ASSERT_TRUE(src.start().ok());
  for (std::uint32_t i = 0; i < 6; ++i) {
    auto f = src.next_frame(0);
    ASSERT_TRUE(f.has_value());
    EXPECT_EQ(f->sequence, i);
    EXPECT_EQ(f->raw[100], raw_at(100, i % 2));
    src.release(*f);
  }
  EXPECT_EQ(clock.now_ns(), 77);
  EXPECT_EQ(src.state(), SourceState::streaming);
  src.stop();
  ASSERT_TRUE(src.start().ok());  // starts over at the first file
  auto f = src.next_frame(0);
  ASSERT_TRUE(f.has_value());
  EXPECT_EQ(f->sequence, 0u);
  EXPECT_EQ(f->raw[100], raw_at(100, 0));
  src.release(*f);
}

TEST_F(DepthFiles, AFullRingKeepsTheFileForLater) {
  Src::Options o;
  o.files = pgms(5);
  Src src(o);
  ASSERT_TRUE(src.start().ok());
  std::vector<DepthFrame> held;
  for (std::size_t i = 0; i < capacity::kDepthRingSlots; ++i) {
    auto f = src.next_frame(0);
    ASSERT_TRUE(f.has_value());
    held.push_back(*f);
  }
  EXPECT_EQ(src.next_frame(0).error().code, Errc::busy);
  src.release(held[0]);
  auto f = src.next_frame(0);
  ASSERT_TRUE(f.has_value());
  EXPECT_EQ(f->sequence, capacity::kDepthRingSlots);  // nothing skipped
  EXPECT_EQ(f->dropped_before, 0u);
  EXPECT_EQ(f->raw[50], raw_at(50, static_cast<std::uint32_t>(capacity::kDepthRingSlots)));
  EXPECT_EQ(held[1].raw[50], raw_at(50, 1));  // held frames untouched
}

TEST_F(DepthFiles, OpenRefusesBadListsAndFilesNamingThem) {
  auto code = [](Src::Options o, std::string* msg = nullptr) {
    Src s(std::move(o));
    Status st = s.open();
    if (msg) *msg = std::string(st.context().view());
    return st.code();
  };
  Src::Options o;
  EXPECT_EQ(code(o), Errc::invalid_argument);  // empty list
  std::string msg;
  o.files = {file("absent.pgm")};
  EXPECT_EQ(code(o, &msg), Errc::not_found);
  EXPECT_NE(msg.find("absent.pgm"), std::string::npos) << msg;
  o.files = pgms(1);
  o.fps = -1;
  EXPECT_EQ(code(o), Errc::invalid_argument);
  o.fps = std::nan("");
  EXPECT_EQ(code(o), Errc::invalid_argument);
  o.fps = 0;
  o.png_units_per_metre = 0;
  EXPECT_EQ(code(o), Errc::invalid_argument);
  o.png_units_per_metre = 1000;

  std::ofstream(dir / "x.tiff") << "whatever";
  o.files = {file("x.tiff")};
  EXPECT_EQ(code(o), Errc::invalid_argument);

  std::ofstream(dir / "junk.png", std::ios::binary) << "\x89PNG\r\n\x1a\n garbage";
  o.files = {pgms(1)[0], file("junk.png")};
  EXPECT_EQ(code(o, &msg), Errc::invalid_argument);
  EXPECT_NE(msg.find("junk.png"), std::string::npos) << msg;

  write_pgm(dir / "big.pgm", 800, 600, std::vector<std::uint16_t>(800 * 600, 900));
  o.files = {file("big.pgm")};
  EXPECT_EQ(code(o, &msg), Errc::capacity_exceeded);
  EXPECT_NE(msg.find("800x600"), std::string::npos) << msg;
  write_png16(dir / "big.png", 1280, 960, std::vector<std::uint16_t>(1280 * 960, 900));
  o.files = {file("big.png")};
  EXPECT_EQ(code(o), Errc::capacity_exceeded);
  write_cloud(dir / "wide.pcd", 641, 2);
  o.files = {file("wide.pcd")};
  EXPECT_EQ(code(o), Errc::capacity_exceeded);

  write_pgm(dir / "small.pgm", 320, 240, std::vector<std::uint16_t>(320 * 240, 900));
  o.files = {file("small.pgm")};
  EXPECT_EQ(code(o, &msg), Errc::invalid_argument);
  EXPECT_NE(msg.find("320x240"), std::string::npos) << msg;
  EXPECT_EQ(msg, file("small.pgm") + ": 320x240 is smaller than 640x480 (frames are Kinect v1 size)");

  // Millimetres in a PGM (stored big-endian as the format says) are not raw disparity.
  write_pgm(dir / "mm.pgm", W, H, std::vector<std::uint16_t>(std::size_t{W} * H, 3000), false);
  o.files = {file("mm.pgm")};
  EXPECT_EQ(code(o, &msg), Errc::invalid_argument);
  EXPECT_NE(msg.find("not raw Kinect disparity"), std::string::npos) << msg;

  // An 8-bit PNG holds no depth (the reader refuses it).
  png_image img{};
  img.version = PNG_IMAGE_VERSION;
  img.width = W;
  img.height = H;
  img.format = PNG_FORMAT_GRAY;
  std::vector<std::uint8_t> grey(std::size_t{W} * H, 9);
  ASSERT_TRUE(png_image_write_to_file(&img, (dir / "g8.png").c_str(), 0, grey.data(), 0, nullptr));
  o.files = {file("g8.png")};
  EXPECT_EQ(code(o), Errc::invalid_argument);

  // An unorganised cloud has no pixel grid.
  io::Cloud flat;
  flat.points.assign(100, Vec3f(0, 0, 1));
  ASSERT_TRUE(sqpose::test::is_ok(io::write_pcd((dir / "flat.pcd").string(), flat)));
  o.files = {file("flat.pcd")};
  EXPECT_EQ(code(o, &msg), Errc::invalid_argument);
  EXPECT_NE(msg.find("not organised"), std::string::npos) << msg;
}

TEST_F(DepthFiles, PerFrameLoadingReportsABadFileAndMovesOn) {
  auto files = pgms(3);
  Src::Options o;
  o.files = files;
  o.loading = Src::Loading::per_frame;
  Src src(o);
  ASSERT_TRUE(src.start().ok());
  // Corrupt file 1 and remove file 2 after open(): both found out when due.
  std::ofstream(files[1], std::ios::binary | std::ios::trunc) << "P5 640 480 65535\n\x01\x02";
  auto f0 = src.next_frame(0);
  ASSERT_TRUE(f0.has_value());
  src.release(*f0);
  auto bad = src.next_frame(0);
  ASSERT_FALSE(bad.has_value());
  EXPECT_EQ(bad.error().code, Errc::invalid_argument);
  const std::string bad_text(bad.error().context.view());
  EXPECT_NE(bad_text.find("f1.pgm"), std::string::npos) << bad_text;
  fs::remove(files[2]);
  EXPECT_EQ(src.next_frame(0).error().code, Errc::not_found);
  EXPECT_EQ(src.next_frame(0).error().code, Errc::unavailable);
  EXPECT_EQ(src.stats().frames, 1u);
  EXPECT_EQ(src.stats().frames_dropped, 2u);

  // With loop, the good file after the bad ones says how many were lost.
  o.loop = true;
  Src again(o);
  ASSERT_EQ(again.start().code(), Errc::not_found);  // file 2 is gone: open() checks
  write_pgm(files[2], W, H, raw_frame(2));
  ASSERT_TRUE(again.start().ok());
  ASSERT_TRUE(again.next_frame(0).has_value());
  EXPECT_EQ(again.next_frame(0).error().code, Errc::invalid_argument);
  auto f2 = again.next_frame(0);
  ASSERT_TRUE(f2.has_value());
  EXPECT_EQ(f2->sequence, 2u);
  EXPECT_EQ(f2->dropped_before, 1u);
  EXPECT_EQ(f2->raw[3], raw_at(3, 2));
}

TEST_F(DepthFiles, PreloadedPlaybackAllocatesNothing) {
  write_cloud(dir / "c.pcd");
  write_png16(dir / "p.png", W, H, std::vector<std::uint16_t>(std::size_t{W} * H, 1500));
  Src::Options o;
  o.files = pgms(2);
  o.files.push_back(file("c.pcd"));
  o.files.push_back(file("p.png"));
  o.loop = true;
  ManualClock clock;
  o.fps = 30;
  Src src(o, clock);
  const Status started = src.start();
  ASSERT_TRUE(started.ok()) << started.message().c_str();
  int frames = 0;
  test::AllocationScope scope;
  for (int i = 0; i < 40; ++i) {
    auto f = src.next_frame(100);
    if (f) {
      ++frames;
      src.release(*f);
    }
  }
  EXPECT_EQ(scope.count(), 0);
  EXPECT_EQ(frames, 40);
}

// ---- the DepthSource contract on a looping mixed list (PGM, PNG, PCD) ----

class FilesHarness {
 public:
  explicit FilesHarness(Src::Loading loading = Src::Loading::preload) : loading_(loading) {}
  bool SetUp() {
    char tmpl[] = "/tmp/sqpose-depthfiles-contract-XXXXXX";
    if (::mkdtemp(tmpl) == nullptr) return false;
    dir_ = tmpl;
    Src::Options o;
    write_pgm(dir_ / "a.pgm", W, H, raw_frame(0));
    write_png16(dir_ / "b.png", W, H, std::vector<std::uint16_t>(std::size_t{W} * H, 1234));
    write_cloud(dir_ / "c.pcd");
    write_pgm(dir_ / "d.pgm", W, H, raw_frame(3));
    for (const char* n : {"a.pgm", "b.png", "c.pcd", "d.pgm"}) o.files.push_back((dir_ / n).string());
    o.loop = true;
    o.loading = loading_;
    src_ = std::make_unique<Src>(o);
    return true;
  }
  ~FilesHarness() {
    if (!dir_.empty()) fs::remove_all(dir_);
  }
  DepthSource& source() { return *src_; }

 private:
  Src::Loading loading_;
  fs::path dir_;
  std::unique_ptr<Src> src_;
};
struct PerFrameFilesHarness : FilesHarness {
  PerFrameFilesHarness() : FilesHarness(Src::Loading::per_frame) {}
};

// ---- the real files in ../shared/data/real ----

fs::path shared() { return fs::path(SQPOSE_SHARED_DATA); }
#define SKIP_IF_ABSENT(p) \
  if (!fs::exists(p)) GTEST_SKIP() << "real data not present: " << (p) << " (../shared/data/real is absent)"

TEST(DepthFilesRealData, TumDepthPng) {
  const fs::path p = shared() / "open3d_test_data" / "TUM_depth.png";
  SKIP_IF_ABSENT(p);
  auto img = io::read_depth_png(p.string());
  ASSERT_TRUE(img.has_value());
  Src::Options o;
  o.files = {p.string()};
  o.png_units_per_metre = 5000;
  Src src(o);
  const Status started = src.start();
  ASSERT_TRUE(started.ok()) << started.message().c_str();
  auto f = src.next_frame(0);
  ASSERT_TRUE(f.has_value());
  const DepthCalibration& c = src.calibration();
  std::size_t valid = 0;
  for (std::size_t i = 0; i < f->raw.size(); ++i) {
    const std::uint16_t s = img->samples[i];
    if (s == 0) {
      ASSERT_EQ(f->raw[i], kRawDepthInvalid);
      continue;
    }
    ++valid;  // 1.46..9.33 m: all inside the table
    ASSERT_LE(std::abs(c.to_metres(f->raw[i]) - s / 5000.0f), half_step(c, f->raw[i])) << i;
  }
  EXPECT_GT(valid, f->raw.size() / 2);
  EXPECT_EQ(src.pixels_out_of_range(), 0u);
}

TEST(DepthFilesRealData, NyuRawPgmPassesThroughExactly) {
  const fs::path p = shared() / "open3d_test_data" / "NYU_depth.pgm";
  SKIP_IF_ABSENT(p);
  Src::Options o;
  o.files = {p.string()};
  Src src(o);
  const Status started = src.start();
  ASSERT_TRUE(started.ok()) << started.message().c_str();
  auto f = src.next_frame(0);
  ASSERT_TRUE(f.has_value());
  std::size_t invalid = 0;
  std::uint16_t lo = 2047, hi = 0;
  for (std::uint16_t v : f->raw) {
    if (v == kRawDepthInvalid) {
      ++invalid;
      continue;
    }
    lo = std::min(lo, v);
    hi = std::max(hi, v);
  }
  // SOURCES.md: values 839..1040, 22 199 pixels at 2047.
  EXPECT_EQ(invalid, 22'199u);
  EXPECT_EQ(lo, 839);
  EXPECT_EQ(hi, 1040);
}

TEST(DepthFilesRealData, MosdCloudsPlayWithTheirFittedIntrinsics) {
  const fs::path d = shared() / "mosd";
  SKIP_IF_ABSENT(d);
  Src::Options o;
  for (const char* n : {"learn0.pcd", "learn33.pcd", "test0.pcd", "test16.pcd"}) {
    o.files.push_back((d / n).string());
  }
  o.loading = Src::Loading::per_frame;
  Src src(o);
  const Status started = src.start();
  ASSERT_TRUE(started.ok()) << started.message().c_str();
  // SOURCES.md: fitted f = 525.0, c = (319.5, 239.5).
  EXPECT_EQ(src.intrinsics_origin(), Src::IntrinsicsOrigin::pcd_fit);
  const DepthIntrinsics& k = src.calibration().intrinsics;
  EXPECT_NEAR(k.fx, 525.0f, 1.0f);
  EXPECT_NEAR(k.fy, 525.0f, 1.0f);
  EXPECT_NEAR(k.cx, 319.5f, 1.0f);
  EXPECT_NEAR(k.cy, 239.5f, 1.0f);
  auto cloud = io::read_pcd(o.files[0]);
  ASSERT_TRUE(cloud.has_value());
  for (std::uint64_t i = 0; i < o.files.size(); ++i) {
    auto f = src.next_frame(0);
    ASSERT_TRUE(f.has_value()) << message(f.error()).c_str();
    EXPECT_EQ(f->sequence, i);
    if (i == 0) {
      std::size_t finite = 0, valid = 0;
      for (std::size_t p = 0; p < f->raw.size(); ++p) {
        const float z = cloud->points[p].z();
        if (std::isfinite(z) && z > 0) ++finite;
        if (f->raw[p] != kRawDepthInvalid) {
          ++valid;
          ASSERT_LE(std::abs(src.calibration().to_metres(f->raw[p]) - z),
                    half_step(src.calibration(), f->raw[p])) << p;
        }
      }
      EXPECT_GT(valid, 1000u);
      EXPECT_EQ(valid + src.pixels_out_of_range(), finite);
    }
    src.release(*f);
  }
  EXPECT_EQ(src.next_frame(0).error().code, Errc::unavailable);
}

}  // namespace

}  // namespace sqpose::hal

#include "depth_source_contract.hpp"

namespace sqpose::hal::test {
INSTANTIATE_TYPED_TEST_SUITE_P(DepthFilesPreload, DepthSourceContract, FilesHarness);
INSTANTIATE_TYPED_TEST_SUITE_P(DepthFilesPerFrame, DepthSourceContract, PerFrameFilesHarness);
}  // namespace sqpose::hal::test
