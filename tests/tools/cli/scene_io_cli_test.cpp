// SPDX-License-Identifier: BSD-3-Clause
// Depth-image readers (16-bit PNG, libfreenect PGM) on good, malformed and real files, and
// `sqpose scene` on rendered frames and bad input: JSON shape, picture, exit codes.
#include <gtest/gtest.h>
#include <png.h>
#include <unistd.h>

#include <algorithm>
#include <cctype>
#include <cstdio>
#include <filesystem>
#include <fstream>
#include <sstream>
#include <string>
#include <vector>

#include "commands.hpp"
#include "scene_frames.hpp"
#include "sqpose/io/cloud_io.hpp"
#include "sqpose/io/image_io.hpp"
#include "sqpose/synth/kinect.hpp"
#include "sqpose/synth/table_scene.hpp"
#include "status_assert.hpp"

namespace sqpose {
namespace {

namespace fs = std::filesystem;

struct TempDir {
  fs::path path;
  TempDir() {
    path = fs::temp_directory_path() / ("sqpose_scene_test_" + std::to_string(::getpid()));
    fs::create_directories(path);
  }
  ~TempDir() { fs::remove_all(path); }
  std::string file(const char* name) const { return (path / name).string(); }
};

// A 16-bit greyscale PNG written with libpng's simplified API (big-endian in the file).
void write_png16(const std::string& path, int w, int h, const std::vector<std::uint16_t>& s) {
  png_image img{};
  img.version = PNG_IMAGE_VERSION;
  img.width = static_cast<png_uint_32>(w);
  img.height = static_cast<png_uint_32>(h);
  img.format = PNG_FORMAT_LINEAR_Y;
  ASSERT_TRUE(png_image_write_to_file(&img, path.c_str(), 0, s.data(), 0, nullptr)) << img.message;
}

void write_bytes(const std::string& path, const std::string& bytes) {
  std::ofstream(path, std::ios::binary) << bytes;
}

std::string pgm(int w, int h, int maxval, const std::vector<std::uint16_t>& s, bool little) {
  std::string b = "P5\n" + std::to_string(w) + " " + std::to_string(h) + "\n" + std::to_string(maxval) + "\n";
  for (std::uint16_t v : s) {
    const char lo = static_cast<char>(v & 0xff), hi = static_cast<char>(v >> 8);
    b += little ? lo : hi;
    b += little ? hi : lo;
  }
  return b;
}

TEST(DepthPng, RoundTripAndRefusals) {
  TempDir t;
  const std::vector<std::uint16_t> s = {0, 1, 1000, 65535, 300, 4000};
  write_png16(t.file("d.png"), 3, 2, s);
  auto r = io::read_depth_png(t.file("d.png"));
  ASSERT_TRUE(r) << test::text(r.error());
  EXPECT_EQ(r->width, 3u);
  EXPECT_EQ(r->height, 2u);
  EXPECT_EQ(r->samples, s);
  // An 8-bit RGB PNG holds no depth.
  const std::vector<std::uint8_t> rgb(4 * 3 * 3, 7);
  ASSERT_TRUE(test::is_ok(io::write_png_rgb(t.file("c.png"), 4, 3, rgb)));
  r = io::read_depth_png(t.file("c.png"));
  ASSERT_FALSE(r);
  EXPECT_NE(test::text(r.error()).find("greyscale"), std::string::npos) << test::text(r.error());
  // Truncated at every length: an error, never a crash.
  std::ifstream in(t.file("d.png"), std::ios::binary);
  const std::string whole((std::istreambuf_iterator<char>(in)), {});
  for (std::size_t n = 0; n < whole.size(); n += 3) {
    write_bytes(t.file("cut.png"), whole.substr(0, n));
    EXPECT_FALSE(io::read_depth_png(t.file("cut.png"))) << n;
  }
  write_bytes(t.file("junk.png"), "this is not a png at all");
  r = io::read_depth_png(t.file("junk.png"));
  ASSERT_FALSE(r);
  EXPECT_NE(test::text(r.error()).find("signature"), std::string::npos);
  EXPECT_FALSE(io::read_depth_png(t.file("missing.png")));
  EXPECT_FALSE(io::write_png_rgb(t.file("x.png"), 4, 3, std::vector<std::uint8_t>(5)).ok());
}

TEST(DepthPgm, ByteOrderFromTheDataAndRefusals) {
  TempDir t;
  const std::vector<std::uint16_t> raw = {2047, 839, 1040, 900, 2047, 563};
  write_bytes(t.file("le.pgm"), pgm(3, 2, 65535, raw, true));
  auto r = io::read_depth_pgm(t.file("le.pgm"));
  ASSERT_TRUE(r) << test::text(r.error());
  EXPECT_TRUE(r->little_endian);
  EXPECT_EQ(r->samples, raw);
  const std::vector<std::uint16_t> mm = {5000, 1200, 0, 3000, 2500, 800};
  write_bytes(t.file("be.pgm"), pgm(3, 2, 65535, mm, false));
  r = io::read_depth_pgm(t.file("be.pgm"));
  ASSERT_TRUE(r) << test::text(r.error());
  EXPECT_FALSE(r->little_endian);
  EXPECT_EQ(r->samples, mm);
  struct Bad {
    std::string bytes;
    const char* why;
  };
  const std::string good = pgm(3, 2, 65535, raw, true);
  for (const Bad& b : {Bad{"P2\n3 2\n65535\n", "P5"}, Bad{"P5\n3\n", "width, height"},
                       Bad{pgm(3, 2, 255, {1, 2, 3, 4, 5, 6}, true), "maxval"},
                       Bad{pgm(3, 2, 2000, raw, true), "above maxval"},
                       Bad{good.substr(0, good.size() - 1), "truncated"},
                       Bad{"P5\n0 2\n65535\n", "size"}, Bad{"", "P5"},
                       // 2^32 x 2^32 wraps to 0 in 64 bits: refused by its sides, not read.
                       Bad{"P5 4294967296 4294967296 65535\n", "size"},
                       Bad{"P5 4294967297 4294967295 65535\n", "size"}}) {
    write_bytes(t.file("bad.pgm"), b.bytes);
    auto e = io::read_depth_pgm(t.file("bad.pgm"));
    ASSERT_FALSE(e) << b.why;
    EXPECT_NE(test::text(e.error()).find(b.why), std::string::npos) << test::text(e.error());
  }
  EXPECT_FALSE(io::read_depth_image(t.file("le.txt")));
}

TEST(DepthPgm, ADamagedSampleNeitherFlipsTheByteOrderNorLosesTheFrame) {
  TempDir t;
  // A libfreenect frame (little-endian raw disparity) with one sample in a thousand
  // damaged to 0xFFFF: still little-endian, the damaged ones read as 2047 (no reading).
  std::vector<std::uint16_t> raw(4000);
  for (std::size_t i = 0; i < raw.size(); ++i) raw[i] = static_cast<std::uint16_t>(i % 7 == 0 ? 2047 : 600 + i % 400);
  std::vector<std::uint16_t> damaged = raw;
  for (std::size_t i : {std::size_t{0}, std::size_t{1234}, std::size_t{3999}, std::size_t{2500}}) damaged[i] = 0xFFFF;
  write_bytes(t.file("d.pgm"), pgm(80, 50, 65535, damaged, true));
  auto r = io::read_depth_pgm(t.file("d.pgm"));
  ASSERT_TRUE(r) << test::text(r.error());
  EXPECT_TRUE(r->little_endian);
  EXPECT_EQ(r->damaged_samples, 4u);
  std::vector<std::uint16_t> want = raw;
  for (std::size_t i : {std::size_t{0}, std::size_t{1234}, std::size_t{3999}, std::size_t{2500}}) want[i] = 2047;
  EXPECT_EQ(r->samples, want);
  // More than one in a thousand does not fit 11 bits: not a raw little-endian frame (read
  // big-endian, as the PGM specification says).
  damaged[7] = damaged[8] = 0xFFFF;
  write_bytes(t.file("d2.pgm"), pgm(80, 50, 65535, damaged, true));
  r = io::read_depth_pgm(t.file("d2.pgm"));
  ASSERT_TRUE(r) << test::text(r.error());
  EXPECT_FALSE(r->little_endian);
  EXPECT_EQ(r->damaged_samples, 0u);
  // A big-endian millimetre frame stays big-endian, whatever its values' low bytes (here
  // a quarter of them read as 11-bit little-endian values).
  std::vector<std::uint16_t> mm(4000);
  for (std::size_t i = 0; i < mm.size(); ++i) mm[i] = static_cast<std::uint16_t>((i % 4 == 0 ? 0x0900 : 0x0898) + i % 5);
  write_bytes(t.file("mm.pgm"), pgm(80, 50, 65535, mm, false));
  r = io::read_depth_pgm(t.file("mm.pgm"));
  ASSERT_TRUE(r) << test::text(r.error());
  EXPECT_FALSE(r->little_endian);
  EXPECT_EQ(r->samples, mm);
  // Both byte orders fit 11 bits everywhere (every byte <= 7): the specification's.
  const std::vector<std::uint16_t> both = {0x0001, 0x0203, 0x0700, 0x0000, 0x0605, 0x0104};
  write_bytes(t.file("both.pgm"), pgm(3, 2, 65535, both, false));
  r = io::read_depth_pgm(t.file("both.pgm"));
  ASSERT_TRUE(r) << test::text(r.error());
  EXPECT_FALSE(r->little_endian);
  EXPECT_EQ(r->samples, both);
}

std::string shared(const char* rel) { return std::string(SQPOSE_SHARED_DATA) + "/" + rel; }

TEST(DepthReal, NyuTumAndFakenectFramesRead) {
  if (!fs::exists(shared("open3d_test_data/NYU_depth.pgm")))
    GTEST_SKIP() << "the real captures are absent (SQPOSE_REAL_DATA_DIR): " << shared("open3d_test_data");
  auto nyu = io::read_depth_image(shared("open3d_test_data/NYU_depth.pgm"));
  ASSERT_TRUE(nyu) << test::text(nyu.error());
  EXPECT_TRUE(nyu->little_endian);
  EXPECT_EQ(nyu->width, 640u);
  EXPECT_EQ(std::count(nyu->samples.begin(), nyu->samples.end(), 2047), 22199);
  std::uint16_t lo = 65535, hi = 0;
  for (std::uint16_t s : nyu->samples)
    if (s != 2047) lo = std::min(lo, s), hi = std::max(hi, s);
  EXPECT_EQ(lo, 839);
  EXPECT_EQ(hi, 1040);
  auto tum = io::read_depth_image(shared("open3d_test_data/TUM_depth.png"));
  ASSERT_TRUE(tum) << test::text(tum.error());
  EXPECT_EQ(tum->height, 480u);
  lo = 65535;
  hi = 0;
  for (std::uint16_t s : tum->samples)
    if (s) lo = std::min(lo, s), hi = std::max(hi, s);
  EXPECT_EQ(lo, 7320);
  EXPECT_EQ(hi, 46655);
  for (const auto& e : fs::directory_iterator(shared("fakenect_openiss"))) {
    if (e.path().extension() != ".pgm") continue;
    auto f = io::read_depth_pgm(e.path().string());
    ASSERT_TRUE(f) << test::text(f.error());
    EXPECT_TRUE(f->little_endian);
    EXPECT_GT(std::count(f->samples.begin(), f->samples.end(), 2047), 10000);
  }
}

int run(std::vector<std::string> args, std::string& out, std::string& err) {
  args.insert(args.begin(), "sqpose");
  std::vector<const char*> argv;
  for (const auto& a : args) argv.push_back(a.c_str());
  std::ostringstream o, e;
  const int rc = cli::run(static_cast<int>(argv.size()), argv.data(), o, e);
  out = o.str();
  err = e.str();
  return rc;
}

TEST(SceneCli, RenderedFramesGiveTheIssuesJson) {
  TempDir t;
  const synth::TableScene ts = synth::make_table_scene(1003);
  // As an organised PCD ...
  io::Cloud c;
  c.points = synth::back_project(ts.frame, ts.camera);
  c.width = static_cast<std::uint32_t>(ts.frame.width);
  c.height = static_cast<std::uint32_t>(ts.frame.height);
  ASSERT_TRUE(test::is_ok(io::write_pcd(t.file("frame.pcd"), c, "binary")));
  std::string out, err;
  ASSERT_EQ(run({"scene", t.file("frame.pcd"), "--png-out", t.file("pic.png")}, out, err), 0) << err;
  EXPECT_EQ(out.rfind("{\"plane\":{\"normal\":[", 0), 0u) << out;
  EXPECT_NE(out.find("\"inliers\":"), std::string::npos);
  const std::size_t n_objects = [&] {
    std::size_t k = 0, pos = 0;
    while ((pos = out.find("\"pixel_bbox\":[", pos)) != std::string::npos) ++k, ++pos;
    return k;
  }();
  EXPECT_EQ(n_objects, ts.scene.objects.size()) << out;
  EXPECT_NE(out.find("\"shape\":{\"a\":["), std::string::npos);
  EXPECT_NE(out.find("\"fit\":{\"method\":\"multiscale\""), std::string::npos);
  EXPECT_NE(out.find("\"points\":"), std::string::npos);
  EXPECT_EQ(out.find("reason"), std::string::npos);
  EXPECT_NE(out.find("],\"time_ms\":"), std::string::npos);
  EXPECT_EQ(out.find("nan"), std::string::npos);
  auto pic = io::read_depth_png(t.file("pic.png"));  // a PNG, but RGB: refused as depth
  ASSERT_FALSE(pic);
  EXPECT_NE(test::text(pic.error()).find("greyscale"), std::string::npos);
  // ... and as a 16-bit millimetre PNG with the renderer's intrinsics.
  std::vector<std::uint16_t> mm(ts.frame.depth.size());
  for (std::size_t i = 0; i < mm.size(); ++i) mm[i] = static_cast<std::uint16_t>(ts.frame.depth[i] * 1000.0f + 0.5f);
  write_png16(t.file("frame.png"), ts.frame.width, ts.frame.height, mm);
  const std::string k = std::to_string(ts.camera.fx) + "," + std::to_string(ts.camera.fy) + "," +
                        std::to_string(ts.camera.cx) + "," + std::to_string(ts.camera.cy);
  std::string out2;
  ASSERT_EQ(run({"scene", t.file("frame.png"), "--intrinsics", k}, out2, err), 0) << err;
  std::size_t k2 = 0;
  for (std::size_t pos = 0; (pos = out2.find("\"pixel_bbox\":[", pos)) != std::string::npos; ++pos) ++k2;
  EXPECT_EQ(k2, n_objects) << out2;
}

// A fragment inside a fitted solid is not listed as an object; the object's "points"
// counts its pixels as well, its fit's "points_in" only those it was fitted to.
TEST(SceneCli, APartIsCountedInItsObjectNotListed) {
  TempDir t;
  const synth::KinectModel cam = test::ideal_camera();
  std::vector<std::size_t> patch;
  const synth::DepthFrame f = test::box_with_sunken_patch(cam, patch);
  io::Cloud c;
  c.points = synth::back_project(f, cam);
  c.width = static_cast<std::uint32_t>(f.width);
  c.height = static_cast<std::uint32_t>(f.height);
  ASSERT_TRUE(test::is_ok(io::write_pcd(t.file("part.pcd"), c, "binary")));
  std::string out, err;
  ASSERT_EQ(run({"scene", t.file("part.pcd")}, out, err), 0) << err;
  std::size_t listed = 0;
  for (std::size_t pos = 0; (pos = out.find("\"pixel_bbox\":[", pos)) != std::string::npos; ++pos) ++listed;
  EXPECT_EQ(listed, 1u) << out;
  auto number_after = [&](const std::string& key) {
    const std::size_t at = out.find("\"" + key + "\":");
    return at == std::string::npos ? -1L : std::stol(out.substr(at + key.size() + 3));
  };
  const long points = number_after("points"), points_in = number_after("points_in");
  ASSERT_GT(points_in, 0) << out;
  EXPECT_EQ(points, points_in + static_cast<long>(patch.size())) << out;
}

TEST(SceneCli, OneDamagedSampleInARealKinectFrameChangesNothingButItself) {
  const std::string nyu = shared("open3d_test_data/NYU_depth.pgm");
  if (!fs::exists(nyu)) GTEST_SKIP() << "the real captures are absent (SQPOSE_REAL_DATA_DIR): " << nyu;
  TempDir t;
  std::ifstream in(nyu, std::ios::binary);
  std::string bytes((std::istreambuf_iterator<char>(in)), {});
  ASSERT_GT(bytes.size(), 640u * 480u * 2u);
  const std::size_t data = bytes.size() - 640u * 480u * 2u;
  // Pixel 0 is 2047 (no reading) in the frame: damaged to 0xFFFF it reads the same.
  ASSERT_EQ(static_cast<unsigned char>(bytes[data]) | (static_cast<unsigned char>(bytes[data + 1]) << 8), 2047);
  bytes[data] = bytes[data + 1] = static_cast<char>(0xFF);
  write_bytes(t.file("damaged.pgm"), bytes);
  std::string want, got, err;
  ASSERT_EQ(run({"scene", nyu}, want, err), 0) << err;
  EXPECT_EQ(err, "");
  ASSERT_EQ(run({"scene", t.file("damaged.pgm")}, got, err), 0) << err;
  EXPECT_NE(err.find("1 sample beyond the Kinect's 11 bits"), std::string::npos) << err;
  // The same plane and objects (time_ms aside).
  auto strip_times = [](std::string s) {
    for (std::size_t at = 0; (at = s.find("\"time_ms\":", at)) != std::string::npos;) {
      std::size_t end = at + 10;
      while (end < s.size() && (std::isdigit(static_cast<unsigned char>(s[end])) || s[end] == '.' || s[end] == 'e' || s[end] == '-')) ++end;
      s.erase(at, end - at);
    }
    return s;
  };
  EXPECT_EQ(strip_times(got), strip_times(want));
  EXPECT_NE(want.find("\"pixel_bbox\""), std::string::npos) << want;
}

TEST(SceneCli, BadInputGivesAReasonOrAnError) {
  TempDir t;
  std::string out, err;
  EXPECT_EQ(run({"scene"}, out, err), 2);
  EXPECT_EQ(run({"scene", t.file("missing.pcd")}, out, err), 1);
  EXPECT_FALSE(err.empty());
  // Everything invalid: a valid answer with a reason.
  write_png16(t.file("zero.png"), 640, 480, std::vector<std::uint16_t>(640 * 480, 0));
  ASSERT_EQ(run({"scene", t.file("zero.png")}, out, err), 0) << err;
  EXPECT_EQ(out.rfind("{\"plane\":null,\"objects\":[],\"reason\":\"no pixel has a valid depth\",\"time_ms\":", 0), 0u) << out;
  // A wall facing the camera: no plane.
  write_png16(t.file("wall.png"), 640, 480, std::vector<std::uint16_t>(640 * 480, 1500));
  ASSERT_EQ(run({"scene", t.file("wall.png")}, out, err), 0) << err;
  EXPECT_NE(out.find("\"reason\":\"no support plane\""), std::string::npos) << out;
  // An empty table: a plane and nothing on it.
  synth::Scene empty;
  const double el = 45.0 * 3.14159265 / 180.0;
  empty.table = {Vec3d(0, -std::cos(el), -std::sin(el)), std::sin(el)};
  const synth::DepthFrame f = synth::render(empty, synth::KinectModel{}, 1);
  std::vector<std::uint16_t> mm(f.depth.size());
  for (std::size_t i = 0; i < mm.size(); ++i) mm[i] = static_cast<std::uint16_t>(f.depth[i] * 1000.0f + 0.5f);
  write_png16(t.file("table.png"), f.width, f.height, mm);
  ASSERT_EQ(run({"scene", t.file("table.png")}, out, err), 0) << err;
  EXPECT_NE(out.find("\"objects\":[],\"reason\":\"nothing graspable on the support plane"), std::string::npos) << out;
  EXPECT_EQ(out.find("\"plane\":null"), std::string::npos);
  // Absurd and malformed intrinsics.
  // (exit 2, a usage error, for every kind of file: the PCD case is below)
  EXPECT_EQ(run({"scene", t.file("table.png"), "--intrinsics", "0,525,320,240"}, out, err), 2);
  EXPECT_NE(err.find("--intrinsics: absurd intrinsics"), std::string::npos) << err;
  EXPECT_EQ(run({"scene", t.file("table.png"), "--intrinsics", "525,525,9000,240"}, out, err), 2);
  EXPECT_NE(err.find("principal point"), std::string::npos) << err;
  EXPECT_EQ(run({"scene", t.file("table.png"), "--intrinsics", "525,525,320"}, out, err), 2);
  EXPECT_EQ(run({"scene", t.file("table.png"), "--depth-scale", "-3"}, out, err), 2);
  EXPECT_EQ(run({"scene", t.file("table.png"), "--bogus", "1"}, out, err), 2);
  // An unorganised cloud has no grid.
  io::Cloud c;
  c.points.assign(100, Vec3f(0, 0, 1));
  c.width = 100;
  ASSERT_TRUE(test::is_ok(io::write_pcd(t.file("flat.pcd"), c, "ascii")));
  EXPECT_EQ(run({"scene", t.file("flat.pcd")}, out, err), 1);
  EXPECT_NE(err.find("organised"), std::string::npos) << err;
  // Absurd intrinsics with an organised cloud: the same usage error as with an image.
  io::Cloud grid;
  grid.points.assign(64 * 48, Vec3f(0, 0, 1));
  grid.width = 64;
  grid.height = 48;
  ASSERT_TRUE(test::is_ok(io::write_pcd(t.file("grid.pcd"), grid, "ascii")));
  EXPECT_EQ(run({"scene", t.file("grid.pcd"), "--intrinsics", "0,525,32,24"}, out, err), 2);
  EXPECT_NE(err.find("--intrinsics: absurd intrinsics"), std::string::npos) << err;
  // ... and with a raw Kinect PGM.
  write_bytes(t.file("raw.pgm"), pgm(64, 48, 65535, std::vector<std::uint16_t>(64 * 48, 800), true));
  EXPECT_EQ(run({"scene", t.file("raw.pgm"), "--intrinsics", "0,525,32,24"}, out, err), 2);
  EXPECT_NE(err.find("--intrinsics: absurd intrinsics"), std::string::npos) << err;
  EXPECT_EQ(run({"scene", t.file("raw.pgm")}, out, err), 0) << err;  // the same file is fine
  // A malformed depth file.
  write_bytes(t.file("bad.pgm"), "P5\n640 480\n65535\nxx");
  EXPECT_EQ(run({"scene", t.file("bad.pgm")}, out, err), 1);
  EXPECT_NE(err.find("truncated"), std::string::npos) << err;
}

TEST(SceneCli, RealFramesOfEveryFormat) {
  if (!fs::exists(shared("open3d_test_data/TUM_depth.png")))
    GTEST_SKIP() << "the real captures are absent (SQPOSE_REAL_DATA_DIR): " << shared("open3d_test_data");
  std::string out, err;
  for (const char* f : {"open3d_test_data/TUM_depth.png", "open3d_test_data/NYU_depth.pgm",
                        "fakenect_openiss/d-1483969349.177955-1349758830.pgm", "mosd/test0.pcd"}) {
    ASSERT_EQ(run({"scene", shared(f)}, out, err), 0) << f << ": " << err;
    EXPECT_EQ(out.rfind("{\"plane\":", 0), 0u) << f;
    EXPECT_EQ(out.find("nan"), std::string::npos) << f;
  }
}

}  // namespace
}  // namespace sqpose
