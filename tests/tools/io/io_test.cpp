// SPDX-License-Identifier: BSD-3-Clause
// Tests of sqpose::io: exact write/read round trips for every PCD DATA type and PLY,
// hand-written fixtures, one-line errors for every class of malformed file, the real
// captures (SQPOSE_REAL_DATA_DIR, read in place), and a truncation / bit-flip fuzz loop.
#include <gtest/gtest.h>
#include <lzf.h>

#include <algorithm>
#include <atomic>
#include <bit>
#include <cerrno>
#include <cmath>
#include <cstring>
#include <filesystem>
#include <fstream>
#include <iterator>
#include <limits>
#include <map>
#include <random>
#include <string>
#include <vector>

#include <unistd.h>

#include "sqpose/io/cloud_io.hpp"
#include "status_assert.hpp"

namespace {

namespace fs = std::filesystem;
using sqpose::Vec3f;
using sqpose::io::Cloud;
using CloudResult = sqpose::Result<Cloud>;
using sqpose::test::is_ok;
// The error's one-line text (sqpose::test::text; several tests name their file `text`).
std::string error_text(const sqpose::Error& e) { return sqpose::test::text(e); }

constexpr float kNaN = std::numeric_limits<float>::quiet_NaN();
constexpr float kInf = std::numeric_limits<float>::infinity();

// A unique directory under the system temp dir, removed with everything in it.
class TempDir {
 public:
  TempDir() {
    static std::atomic<int> counter{0};
    dir_ = fs::temp_directory_path() /
           ("sqpose_io_test_" + std::to_string(::getpid()) + "_" + std::to_string(counter++));
    fs::remove_all(dir_);
    fs::create_directories(dir_);
  }
  ~TempDir() {
    std::error_code ec;
    fs::remove_all(dir_, ec);
  }
  TempDir(const TempDir&) = delete;
  TempDir& operator=(const TempDir&) = delete;

  std::string path(const std::string& name) const { return (dir_ / name).string(); }
  const fs::path& dir() const { return dir_; }

  // Writes raw bytes (no atomic rename: the test needs exact, possibly broken files).
  std::string write(const std::string& name, std::string_view bytes) const {
    const std::string p = path(name);
    std::ofstream f(p, std::ios::binary | std::ios::trunc);
    f.write(bytes.data(), static_cast<std::streamsize>(bytes.size()));
    return p;
  }

 private:
  fs::path dir_;
};

std::string slurp(const std::string& path) {
  std::ifstream f(path, std::ios::binary);
  return {std::istreambuf_iterator<char>(f), std::istreambuf_iterator<char>()};
}

template <typename T>
void put(std::string& s, T v) {
  s.append(reinterpret_cast<const char*>(&v), sizeof v);
}
template <typename T>
void put_be(std::string& s, T v) {
  char b[sizeof v];
  std::memcpy(b, &v, sizeof v);
  std::reverse(b, b + sizeof v);
  s.append(b, sizeof v);
}

// A valid LZF stream made only of literal runs (control byte = run length - 1, <= 31), so a
// test can build binary_compressed files without going through the writer under test.
std::string lzf_literal(std::string_view raw) {
  std::string out;
  for (std::size_t i = 0; i < raw.size(); i += 32) {
    const std::size_t n = std::min<std::size_t>(32, raw.size() - i);
    out += static_cast<char>(n - 1);
    out.append(raw.substr(i, n));
  }
  return out;
}

bool same_float(float a, float b) {
  return (std::isnan(a) && std::isnan(b)) ||
         std::bit_cast<std::uint32_t>(a) == std::bit_cast<std::uint32_t>(b);
}

::testing::AssertionResult same_cloud(const Cloud& a, const Cloud& b) {
  if (a.width != b.width || a.height != b.height) {
    return ::testing::AssertionFailure() << "size " << a.width << "x" << a.height << " vs "
                                         << b.width << "x" << b.height;
  }
  if (a.points.size() != b.points.size()) {
    return ::testing::AssertionFailure() << a.points.size() << " vs " << b.points.size() << " points";
  }
  for (std::size_t i = 0; i < a.points.size(); ++i) {
    for (int k = 0; k < 3; ++k) {
      if (!same_float(a.points[i][k], b.points[i][k])) {
        return ::testing::AssertionFailure() << "point " << i << " coord " << k << ": "
                                             << a.points[i][k] << " vs " << b.points[i][k];
      }
    }
  }
  if (a.labels != b.labels) return ::testing::AssertionFailure() << "labels differ";
  return ::testing::AssertionSuccess();
}

// The result is an error, its message is one non-empty line containing `keyword`.
::testing::AssertionResult is_error(const CloudResult& r, std::string_view keyword = "") {
  if (r.has_value()) {
    return ::testing::AssertionFailure() << "expected an error, got " << r->points.size() << " points";
  }
  const std::string e = error_text(r.error());
  if (e.empty()) return ::testing::AssertionFailure() << "empty error message";
  // Every message a test checks fits the error's context whole: none is cut.
  if (r.error().context.truncated()) return ::testing::AssertionFailure() << "cut: " << e;
  if (e.find('\n') != std::string::npos) return ::testing::AssertionFailure() << "multi-line: " << e;
  if (e.find(keyword) == std::string::npos) {
    return ::testing::AssertionFailure() << "message lacks '" << keyword << "': " << e;
  }
  return ::testing::AssertionSuccess() << e;
}

// Replaces the line starting with `key` (up to its '\n') by `line` ("" removes it).
std::string with_line(std::string text, std::string_view key, std::string_view line) {
  std::string after_newline = "\n";  // appended: g++ 12 warns falsely on "\n" + std::string
  after_newline += key;
  const std::size_t at = text.starts_with(key) ? 0 : text.find(after_newline);
  if (at == std::string::npos) {
    ADD_FAILURE() << "no line " << key;
    return text;
  }
  const std::size_t begin = at == 0 ? 0 : at + 1;
  const std::size_t end = text.find('\n', begin);
  text.replace(begin, end - begin + 1, line.empty() ? std::string() : std::string(line) + "\n");
  return text;
}

std::string pcd_header(std::string_view fields, std::string_view size, std::string_view type,
                       std::string_view count, std::uint64_t width, std::uint64_t height,
                       std::string_view data) {
  return "# .PCD v0.7 - Point Cloud Data file format\nVERSION 0.7\nFIELDS " + std::string(fields) +
         "\nSIZE " + std::string(size) + "\nTYPE " + std::string(type) + "\nCOUNT " +
         std::string(count) + "\nWIDTH " + std::to_string(width) + "\nHEIGHT " +
         std::to_string(height) + "\nVIEWPOINT 0 0 0 1 0 0 0\nPOINTS " +
         std::to_string(width * height) + "\nDATA " + std::string(data) + "\n";
}

// Points that stress exactness: NaN, +-inf, -0, extremes, denormals.
std::vector<Vec3f> tricky_points() {
  return {Vec3f(0.0f, -0.0f, 1.0f),
          Vec3f(kNaN, kNaN, kNaN),
          Vec3f(0.1f, -0.2f, 0.3f),
          Vec3f(std::numeric_limits<float>::max(), std::numeric_limits<float>::lowest(), 1e-7f),
          Vec3f(std::numeric_limits<float>::denorm_min(), std::numeric_limits<float>::min(), -1e30f),
          Vec3f(kInf, -kInf, 123.456f),
          Vec3f(3.14159274f, 2.71828183f, -0.000123f),
          Vec3f(1.0f, kNaN, 2.0f)};
}

class IoTest : public ::testing::Test {
 protected:
  TempDir tmp_;
};

// ---------------------------------------------------------------------------------------
// Round trips

class PcdRoundTrip : public IoTest, public ::testing::WithParamInterface<const char*> {};

TEST_P(PcdRoundTrip, UnorganisedWithNanAndLabels) {
  Cloud c;
  c.points = tricky_points();
  c.width = static_cast<std::uint32_t>(c.points.size());
  c.labels = {0, 1, 2, 9, 20, 4294967295u, 31, 7};
  const std::string p = tmp_.path("a.pcd");
  ASSERT_TRUE(is_ok(sqpose::io::write_pcd(p, c, GetParam())));
  const CloudResult r = sqpose::io::read_pcd(p);
  ASSERT_TRUE(r.has_value()) << error_text(r.error());
  EXPECT_TRUE(same_cloud(*r, c));
  EXPECT_FALSE(r->organised());
}

TEST_P(PcdRoundTrip, Organised4x3) {
  Cloud c;
  c.width = 4;
  c.height = 3;
  for (int v = 0; v < 3; ++v) {
    for (int u = 0; u < 4; ++u) {
      const bool hole = (u + v) % 3 == 0;
      c.points.push_back(hole ? Vec3f(kNaN, kNaN, kNaN)
                              : Vec3f(0.01f * static_cast<float>(u), 0.02f * static_cast<float>(v), 1.5f));
      c.labels.push_back(static_cast<std::uint32_t>(hole ? 0 : 10 * v + u));
    }
  }
  const std::string p = tmp_.path("org.pcd");
  ASSERT_TRUE(is_ok(sqpose::io::write_pcd(p, c, GetParam())));
  const CloudResult r = sqpose::io::read_pcd(p);
  ASSERT_TRUE(r.has_value()) << error_text(r.error());
  EXPECT_TRUE(r->organised());
  EXPECT_TRUE(same_cloud(*r, c));
  EXPECT_TRUE(std::isnan(r->points[0].x()));  // (u, v) = (0, 0) is a hole
  EXPECT_FLOAT_EQ(r->points[1 * 4 + 1].x(), 0.01f);  // index = v * width + u
  EXPECT_FLOAT_EQ(r->points[2 * 4 + 0].y(), 0.04f);
  EXPECT_EQ(r->labels[2 * 4 + 3], 23u);
}

TEST_P(PcdRoundTrip, NoLabelsAndWidthZeroMeansUnorganised) {
  Cloud c;
  for (int i = 0; i < 100; ++i) c.points.emplace_back(static_cast<float>(i), 0.5f, -static_cast<float>(i));
  // width 0, height 1: the writer uses width = points.size()
  const std::string p = tmp_.path("nolabel.pcd");
  ASSERT_TRUE(is_ok(sqpose::io::write_pcd(p, c, GetParam())));
  const CloudResult r = sqpose::io::read_pcd(p);
  ASSERT_TRUE(r.has_value()) << error_text(r.error());
  EXPECT_EQ(r->width, 100u);
  EXPECT_EQ(r->height, 1u);
  EXPECT_TRUE(r->labels.empty());
  c.width = 100;
  EXPECT_TRUE(same_cloud(*r, c));
}

TEST_P(PcdRoundTrip, EmptyCloud) {
  const std::string p = tmp_.path("empty.pcd");
  ASSERT_TRUE(is_ok(sqpose::io::write_pcd(p, Cloud{}, GetParam())));
  const CloudResult r = sqpose::io::read_pcd(p);
  ASSERT_TRUE(r.has_value()) << error_text(r.error());
  EXPECT_TRUE(r->points.empty());
  EXPECT_EQ(r->width, 0u);
}

INSTANTIATE_TEST_SUITE_P(AllDataTypes, PcdRoundTrip,
                         ::testing::Values("ascii", "binary", "binary_compressed"));

TEST_F(IoTest, CompressedWriterUsesLzfFieldByField) {
  Cloud c;
  constexpr std::size_t n = 1000;
  for (std::size_t i = 0; i < n; ++i) {
    c.points.emplace_back(static_cast<float>(i % 10), 2.0f, 3.0f);
    c.labels.push_back(static_cast<std::uint32_t>(i % 3));
  }
  const std::string p = tmp_.path("c.pcd");
  ASSERT_TRUE(is_ok(sqpose::io::write_pcd(p, c, "binary_compressed")));
  const std::string bytes = slurp(p);
  const std::string marker = "DATA binary_compressed\n";
  const std::size_t at = bytes.find(marker);
  ASSERT_NE(at, std::string::npos);
  const std::size_t off = at + marker.size();
  ASSERT_GE(bytes.size(), off + 8);
  std::uint32_t csize = 0, usize = 0;
  std::memcpy(&csize, bytes.data() + off, 4);
  std::memcpy(&usize, bytes.data() + off + 4, 4);
  EXPECT_EQ(usize, n * 16);
  EXPECT_EQ(bytes.size(), off + 8 + csize);
  EXPECT_LT(csize, usize / 4) << "repetitive data should compress well";
  std::vector<char> raw(usize);
  ASSERT_EQ(lzf_decompress(bytes.data() + off + 8, csize, raw.data(), usize), usize);
  // Field by field: all x, then all y, all z, all labels.
  for (std::size_t i = 0; i < n; ++i) {
    float x = 0, y = 0, z = 0;
    std::uint32_t l = 0;
    std::memcpy(&x, raw.data() + 4 * i, 4);
    std::memcpy(&y, raw.data() + 4 * (n + i), 4);
    std::memcpy(&z, raw.data() + 4 * (2 * n + i), 4);
    std::memcpy(&l, raw.data() + 4 * (3 * n + i), 4);
    ASSERT_EQ(x, static_cast<float>(i % 10)) << i;
    ASSERT_EQ(y, 2.0f);
    ASSERT_EQ(z, 3.0f);
    ASSERT_EQ(l, i % 3);
  }
}

TEST_F(IoTest, PlyRoundTripBinaryAndAscii) {
  const std::vector<Vec3f> pts = tricky_points();
  for (bool binary : {true, false}) {
    SCOPED_TRACE(binary ? "binary" : "ascii");
    const std::string p = tmp_.path(binary ? "b.ply" : "a.ply");
    ASSERT_TRUE(is_ok(sqpose::io::write_ply(p, pts, binary)));
    const CloudResult r = sqpose::io::read_ply(p);
    ASSERT_TRUE(r.has_value()) << error_text(r.error());
    Cloud want;
    want.points = pts;
    want.width = static_cast<std::uint32_t>(pts.size());
    EXPECT_TRUE(same_cloud(*r, want));
    EXPECT_EQ(slurp(p).find(binary ? "format binary_little_endian 1.0" : "format ascii 1.0"), 4u);
  }
}

TEST_F(IoTest, WritersRejectBadInputAndWriteAtomically) {
  Cloud c;
  c.points = {Vec3f(1, 2, 3), Vec3f(4, 5, 6)};
  const std::string p = tmp_.path("w.pcd");
  // A refused write: its one-line message names the file, then what is wrong.
  const auto refusal = [](const sqpose::Status& s) { return s.ok() ? std::string("(written)") : error_text(s.error()); };
  const sqpose::Status lz4 = sqpose::io::write_pcd(p, c, "binary_lz4");
  EXPECT_EQ(lz4.code(), sqpose::Errc::invalid_argument);
  EXPECT_EQ(refusal(lz4).rfind(p + ": unknown PCD DATA type 'binary_lz4'", 0), 0u) << refusal(lz4);
  Cloud bad_labels = c;
  bad_labels.labels = {1};
  EXPECT_NE(refusal(sqpose::io::write_pcd(p, bad_labels)).find("labels"), std::string::npos);
  Cloud bad_grid = c;
  bad_grid.width = 3;
  bad_grid.height = 2;
  EXPECT_NE(refusal(sqpose::io::write_pcd(p, bad_grid)).find("WIDTH"), std::string::npos);
  EXPECT_FALSE(fs::exists(p)) << "a rejected write must not create the file";

  const sqpose::Status no_dir = sqpose::io::write_pcd(tmp_.path("no/such/dir/x.pcd"), c);
  EXPECT_EQ(no_dir.code(), sqpose::Errc::io);
  EXPECT_EQ(no_dir.error().sys_errno, ENOENT);
  EXPECT_NE(refusal(no_dir).find("cannot create a temporary file"), std::string::npos) << refusal(no_dir);
  EXPECT_FALSE(sqpose::io::write_ply(tmp_.path("no/such/dir/x.ply"), c.points).ok());

  // Overwrite an existing file; afterwards only the target exists (no temp files left).
  tmp_.write("w.pcd", "old contents");
  ASSERT_TRUE(is_ok(sqpose::io::write_pcd(p, c)));
  ASSERT_TRUE(is_ok(sqpose::io::write_ply(tmp_.path("w.ply"), c.points)));
  std::vector<std::string> names;
  for (const auto& e : fs::directory_iterator(tmp_.dir())) names.push_back(e.path().filename().string());
  std::sort(names.begin(), names.end());
  EXPECT_EQ(names, (std::vector<std::string>{"w.pcd", "w.ply"}));
  const CloudResult r = sqpose::io::read_pcd(p);
  ASSERT_TRUE(r.has_value()) << error_text(r.error());
  EXPECT_EQ(r->points.size(), 2u);
}

// ---------------------------------------------------------------------------------------
// Hand-written fixtures

TEST_F(IoTest, AsciiPcdWithNanAndExtraField) {
  const std::string text =
      "# .PCD v0.7 - Point Cloud Data file format\n"
      "VERSION 0.7\nFIELDS x y z rgb\nSIZE 4 4 4 4\nTYPE F F F F\nCOUNT 1 1 1 1\n"
      "WIDTH 4\nHEIGHT 1\nVIEWPOINT 0 0 0 1 0 0 0\nPOINTS 4\nDATA ascii\n"
      "0.5 -1.25 2 4.2108e+06\n"
      "nan nan nan 0\n"
      "\n"
      "NaN -nan 1e-3 1.5\r\n"
      "+3 -4.5e2 inf -2\n";
  const CloudResult r = sqpose::io::read_pcd(tmp_.write("nan.pcd", text));
  ASSERT_TRUE(r.has_value()) << error_text(r.error());
  ASSERT_EQ(r->points.size(), 4u);
  EXPECT_EQ(r->points[0], Vec3f(0.5f, -1.25f, 2.0f));
  EXPECT_TRUE(std::isnan(r->points[1].x()) && std::isnan(r->points[1].y()) && std::isnan(r->points[1].z()));
  EXPECT_TRUE(std::isnan(r->points[2].x()) && std::isnan(r->points[2].y()));
  EXPECT_FLOAT_EQ(r->points[2].z(), 1e-3f);
  EXPECT_EQ(r->points[3], Vec3f(3.0f, -450.0f, kInf));
  EXPECT_TRUE(r->labels.empty());
}

TEST_F(IoTest, AsciiPcdV06HeaderWithLabelAndCount) {
  // v0.6: no VIEWPOINT; a COUNT 3 field between the coordinates; an I2 label.
  const std::string text =
      "VERSION .6\nFIELDS label x normal y z\nSIZE 2 8 4 8 4\nTYPE I F F F F\nCOUNT 1 1 3 1 1\n"
      "WIDTH 2\nHEIGHT 1\nPOINTS 2\nDATA ascii\n"
      "-1 1.5 0 0 1 2.5 3.5\n"
      "42 4 1 1 1 5 6\n";
  const CloudResult r = sqpose::io::read_pcd(tmp_.write("v06.pcd", text));
  ASSERT_TRUE(r.has_value()) << error_text(r.error());
  ASSERT_EQ(r->points.size(), 2u);
  EXPECT_EQ(r->points[0], Vec3f(1.5f, 2.5f, 3.5f));
  EXPECT_EQ(r->points[1], Vec3f(4.0f, 5.0f, 6.0f));
  EXPECT_EQ(r->labels, (std::vector<std::uint32_t>{0xFFFFFFFFu, 42u}));
}

TEST_F(IoTest, BinaryPcdWithRgbAndDoubleCoordinates) {
  std::string f = pcd_header("rgb x y z normal label", "4 8 8 8 4 2", "F F F F F U", "1 1 1 1 3 1",
                             3, 1, "binary");
  const double xs[3] = {0.25, -1e-3, 1e300};
  for (int i = 0; i < 3; ++i) {
    put<float>(f, 1.0f);                      // rgb
    put<double>(f, xs[i]);                    // x
    put<double>(f, 10.0 + i);                 // y
    put<double>(f, i == 1 ? std::nan("") : -2.0);  // z
    for (int k = 0; k < 3; ++k) put<float>(f, 9.0f);  // normal[3]
    put<std::uint16_t>(f, static_cast<std::uint16_t>(65535 - i));
  }
  const CloudResult r = sqpose::io::read_pcd(tmp_.write("b.pcd", f));
  ASSERT_TRUE(r.has_value()) << error_text(r.error());
  ASSERT_EQ(r->points.size(), 3u);
  EXPECT_EQ(r->points[0], Vec3f(0.25f, 10.0f, -2.0f));
  EXPECT_FLOAT_EQ(r->points[1].x(), -1e-3f);
  EXPECT_TRUE(std::isnan(r->points[1].z()));
  EXPECT_EQ(r->points[2].x(), kInf);  // 1e300 does not fit a float
  EXPECT_EQ(r->labels, (std::vector<std::uint32_t>{65535u, 65534u, 65533u}));
}

TEST_F(IoTest, BinaryCompressedFieldLayoutFromHandMadeFile) {
  // Like mOSD: label x y z rgba, plus a COUNT 2 field, stored column by column.
  constexpr int n = 5;
  std::string cols;
  for (int i = 0; i < n; ++i) put<std::uint32_t>(cols, static_cast<std::uint32_t>(20 + i));  // label
  for (int i = 0; i < n; ++i) put<float>(cols, 0.1f * static_cast<float>(i));               // x
  for (int i = 0; i < n; ++i) put<float>(cols, i == 3 ? kNaN : 1.0f);                       // y
  for (int i = 0; i < n; ++i) put<float>(cols, 2.0f + static_cast<float>(i));               // z
  for (int i = 0; i < n; ++i) put<std::uint32_t>(cols, 0x00FF00FFu);                        // rgba
  for (int i = 0; i < 2 * n; ++i) put<std::uint16_t>(cols, 7);                              // pair[2]
  const std::string packed = lzf_literal(cols);
  std::string f = pcd_header("label x y z rgba pair", "4 4 4 4 4 2", "U F F F U U", "1 1 1 1 1 2",
                             n, 1, "binary_compressed");
  put<std::uint32_t>(f, static_cast<std::uint32_t>(packed.size()));
  put<std::uint32_t>(f, static_cast<std::uint32_t>(cols.size()));
  f += packed;
  const CloudResult r = sqpose::io::read_pcd(tmp_.write("c.pcd", f));
  ASSERT_TRUE(r.has_value()) << error_text(r.error());
  ASSERT_EQ(r->points.size(), static_cast<std::size_t>(n));
  for (int i = 0; i < n; ++i) {
    EXPECT_FLOAT_EQ(r->points[i].x(), 0.1f * static_cast<float>(i));
    EXPECT_FLOAT_EQ(r->points[i].z(), 2.0f + static_cast<float>(i));
    EXPECT_EQ(r->labels[i], static_cast<std::uint32_t>(20 + i));
  }
  EXPECT_TRUE(std::isnan(r->points[3].y()));
  EXPECT_EQ(r->points[4].y(), 1.0f);
}

TEST_F(IoTest, PlyAsciiWithExtraPropertiesAndFaces) {
  const std::string text =
      "ply\nformat ascii 1.0\ncomment made by hand\nobj_info scanner x\n"
      "element vertex 3\nproperty float x\nproperty float y\nproperty float z\n"
      "property float nx\nproperty uchar red\nproperty int32 id\n"
      "element face 2\nproperty list uchar int vertex_indices\nend_header\n"
      "0.5 1.5 2.5 0 255 1\n"
      "-1 -2 -3 1 0 2\n"
      "nan 0 1e2 0.5 128 3\n"
      "3 0 1 2\n"
      "4 0 1 2 0\n";
  const CloudResult r = sqpose::io::read_ply(tmp_.write("a.ply", text));
  ASSERT_TRUE(r.has_value()) << error_text(r.error());
  ASSERT_EQ(r->points.size(), 3u);
  EXPECT_EQ(r->width, 3u);
  EXPECT_EQ(r->height, 1u);
  EXPECT_EQ(r->points[0], Vec3f(0.5f, 1.5f, 2.5f));
  EXPECT_EQ(r->points[1], Vec3f(-1.0f, -2.0f, -3.0f));
  EXPECT_TRUE(std::isnan(r->points[2].x()));
  EXPECT_EQ(r->points[2].z(), 100.0f);
}

TEST_F(IoTest, PlyBinaryLittleEndianDoubles) {
  std::string f =
      "ply\r\nformat binary_little_endian 1.0\r\ncomment doubles\r\n"
      "element vertex 2\r\nproperty uchar flag\r\nproperty double x\r\nproperty double y\r\n"
      "property double z\r\nproperty ushort intensity\r\n"
      "element face 1\r\nproperty list uchar uint vertex_indices\r\nend_header\r\n";
  put<std::uint8_t>(f, 1);
  put<double>(f, 0.125);
  put<double>(f, -7.5);
  put<double>(f, 1e6);
  put<std::uint16_t>(f, 999);
  put<std::uint8_t>(f, 0);
  put<double>(f, 1.0 / 3.0);
  put<double>(f, 0.0);
  put<double>(f, std::nan(""));
  put<std::uint16_t>(f, 1);
  put<std::uint8_t>(f, 3);  // face: 3 indices
  for (std::uint32_t k = 0; k < 3; ++k) put<std::uint32_t>(f, k);
  const CloudResult r = sqpose::io::read_ply(tmp_.write("d.ply", f));
  ASSERT_TRUE(r.has_value()) << error_text(r.error());
  ASSERT_EQ(r->points.size(), 2u);
  EXPECT_EQ(r->points[0], Vec3f(0.125f, -7.5f, 1e6f));
  EXPECT_EQ(r->points[1].x(), static_cast<float>(1.0 / 3.0));
  EXPECT_TRUE(std::isnan(r->points[1].z()));
}

TEST_F(IoTest, PlyBinaryBigEndianAndElementBeforeVertex) {
  std::string f =
      "ply\nformat binary_big_endian 1.0\n"
      "element camera 2\nproperty float k\nproperty list int short ids\n"
      "element vertex 2\nproperty short x\nproperty int y\nproperty float z\nend_header\n";
  for (int c = 0; c < 2; ++c) {  // camera: k, then a list of c+1 shorts
    put_be<float>(f, 1.0f);
    put_be<std::int32_t>(f, c + 1);
    for (int k = 0; k <= c; ++k) put_be<std::int16_t>(f, 5);
  }
  put_be<std::int16_t>(f, -3);
  put_be<std::int32_t>(f, 70000);
  put_be<float>(f, 0.5f);
  put_be<std::int16_t>(f, 4);
  put_be<std::int32_t>(f, -1);
  put_be<float>(f, -0.25f);
  const CloudResult r = sqpose::io::read_ply(tmp_.write("be.ply", f));
  ASSERT_TRUE(r.has_value()) << error_text(r.error());
  ASSERT_EQ(r->points.size(), 2u);
  EXPECT_EQ(r->points[0], Vec3f(-3.0f, 70000.0f, 0.5f));
  EXPECT_EQ(r->points[1], Vec3f(4.0f, -1.0f, -0.25f));
}

TEST_F(IoTest, PlyAsciiElementBeforeVertex) {
  const std::string text =
      "ply\nformat ascii 1.0\nelement material 1\nproperty list uchar float rgb\n"
      "element vertex 1\nproperty double z\nproperty double y\nproperty double x\nend_header\n"
      "3 0.1 0.2 0.3\n"
      "1 2 3\n";
  const CloudResult r = sqpose::io::read_ply(tmp_.write("m.ply", text));
  ASSERT_TRUE(r.has_value()) << error_text(r.error());
  ASSERT_EQ(r->points.size(), 1u);
  EXPECT_EQ(r->points[0], Vec3f(3.0f, 2.0f, 1.0f));
}

TEST_F(IoTest, ReadCloudDispatchesByExtensionAndContent) {
  const std::vector<Vec3f> pts = {Vec3f(1, 2, 3)};
  Cloud c;
  c.points = pts;
  ASSERT_TRUE(is_ok(sqpose::io::write_pcd(tmp_.path("UPPER.PCD"), c, "ascii")));
  ASSERT_TRUE(is_ok(sqpose::io::write_ply(tmp_.path("Mixed.Ply"), pts)));
  ASSERT_TRUE(is_ok(sqpose::io::write_pcd(tmp_.path("pcd_no_ext"), c, "binary")));
  ASSERT_TRUE(is_ok(sqpose::io::write_ply(tmp_.path("ply.xyz"), pts, false)));
  for (const char* name : {"UPPER.PCD", "Mixed.Ply", "pcd_no_ext", "ply.xyz"}) {
    SCOPED_TRACE(name);
    const CloudResult r = sqpose::io::read_cloud(tmp_.path(name));
    ASSERT_TRUE(r.has_value()) << error_text(r.error());
    ASSERT_EQ(r->points.size(), 1u);
    EXPECT_EQ(r->points[0], pts[0]);
  }
  // "VERSION" sniffing (no "# .PCD" comment line).
  const std::string v = tmp_.write("v.dat", "VERSION 0.7\nFIELDS x y z\nSIZE 4 4 4\nTYPE F F F\n"
                                            "WIDTH 1\nHEIGHT 1\nPOINTS 1\nDATA ascii\n1 2 3\n");
  EXPECT_TRUE(sqpose::io::read_cloud(v).has_value());
  EXPECT_TRUE(is_error(sqpose::io::read_cloud(tmp_.write("x.txt", "1 2 3\n")), "unknown point-cloud format"));
  EXPECT_TRUE(is_error(sqpose::io::read_cloud(tmp_.write("e.bin", "")), "empty"));
  EXPECT_TRUE(is_error(sqpose::io::read_cloud(tmp_.path("missing.pcd")), "cannot open"));
  // A .pcd name wins over the content.
  EXPECT_TRUE(is_error(sqpose::io::read_cloud(tmp_.write("liar.pcd", "ply\nformat ascii 1.0\n")), "not a PCD"));
}

// ---------------------------------------------------------------------------------------
// Malformed files

struct BadCase {
  const char* name;
  std::string bytes;
  const char* keyword;
};

const std::string kGoodPcd =
    "# .PCD v0.7 - Point Cloud Data file format\nVERSION 0.7\nFIELDS x y z\nSIZE 4 4 4\n"
    "TYPE F F F\nCOUNT 1 1 1\nWIDTH 2\nHEIGHT 1\nVIEWPOINT 0 0 0 1 0 0 0\nPOINTS 2\n"
    "DATA ascii\n1 2 3\n4 5 6\n";

std::string compressed_pcd(std::uint64_t width, std::uint32_t csize, std::uint32_t usize,
                           std::string_view block, std::string_view fields = "x y z",
                           std::string_view size = "4 4 4", std::string_view type = "F F F",
                           std::string_view count = "1 1 1") {
  std::string f = pcd_header(fields, size, type, count, width, 1, "binary_compressed");
  put(f, csize);
  put(f, usize);
  f += block;
  return f;
}

std::vector<BadCase> bad_pcds() {
  const std::string g = kGoodPcd;
  std::string binary = pcd_header("x y z", "4 4 4", "F F F", "1 1 1", 2, 1, "binary");
  std::string short_binary = binary + std::string(20, '\0');  // needs 24 bytes
  std::string huge_binary = with_line(with_line(binary, "WIDTH", "WIDTH 50000000"), "POINTS",
                                      "POINTS 50000000") + std::string(64, '\0');
  const std::string raw24(24, '\x01');
  const std::string good_block = lzf_literal(raw24);
  const auto csz = static_cast<std::uint32_t>(good_block.size());
  return {
      {"empty file", "", "empty"},
      {"bad magic", "hello world\nthis is not a cloud\n", "not a PCD"},
      {"ply given to read_pcd", "ply\nformat ascii 1.0\nend_header\n", "not a PCD"},
      {"binary garbage", std::string("\x89PNG\r\n\x1a\n\0\0\0\rIHDR", 16), "not a PCD"},
      {"only comments", "# .PCD v0.7\n# nothing else\n", "FIELDS"},
      {"missing FIELDS", with_line(g, "FIELDS", ""), "FIELDS"},
      {"missing SIZE", with_line(g, "SIZE", ""), "SIZE"},
      {"missing TYPE", with_line(g, "TYPE", ""), "TYPE"},
      {"missing POINTS", with_line(g, "POINTS", ""), "POINTS"},
      {"missing WIDTH", with_line(g, "WIDTH", ""), "WIDTH"},
      {"missing DATA", "VERSION 0.7\nFIELDS x y z\nSIZE 4 4 4\nTYPE F F F\nPOINTS 1\n", "DATA"},
      {"unknown DATA", with_line(g, "DATA", "DATA binary_lz4"), "unknown DATA type"},
      {"DATA without value", with_line(g, "DATA", "DATA"), "DATA"},
      {"unknown header key", with_line(g, "VIEWPOINT", "COLOUR red"), "unknown line"},
      {"duplicate key", with_line(g, "HEIGHT", "HEIGHT 1\nHEIGHT 1"), "duplicate"},
      {"bad VIEWPOINT", with_line(g, "VIEWPOINT", "VIEWPOINT 0 0 0"), "VIEWPOINT"},
      {"POINTS != WIDTH*HEIGHT", with_line(g, "POINTS", "POINTS 3"), "WIDTH * HEIGHT"},
      {"WIDTH 0", with_line(g, "WIDTH", "WIDTH 0"), "WIDTH * HEIGHT"},
      {"WIDTH not a number", with_line(g, "WIDTH", "WIDTH two"), "WIDTH"},
      {"POINTS negative", with_line(g, "POINTS", "POINTS -2"), "POINTS"},
      {"POINTS over the cap",
       with_line(with_line(g, "WIDTH", "WIDTH 60000000"), "POINTS", "POINTS 60000000"), "limit"},
      {"SIZE count", with_line(g, "SIZE", "SIZE 4 4"), "SIZE has 2 entries"},
      {"TYPE count", with_line(g, "TYPE", "TYPE F F F F"), "TYPE has 4 entries"},
      {"COUNT count", with_line(g, "COUNT", "COUNT 1"), "COUNT has 1 entries"},
      {"bad SIZE", with_line(g, "SIZE", "SIZE 4 4 3"), "SIZE must be"},
      {"bad TYPE", with_line(g, "TYPE", "TYPE F F Q"), "TYPE must be"},
      {"F with SIZE 2", with_line(g, "SIZE", "SIZE 4 4 2"), "TYPE F needs SIZE 4 or 8"},
      {"integer z", with_line(g, "TYPE", "TYPE F F U"), "'z'"},
      {"COUNT 0", with_line(g, "COUNT", "COUNT 1 1 0"), "COUNT must be"},
      {"z with COUNT 2", with_line(g, "COUNT", "COUNT 1 1 2"), "COUNT 1"},
      {"no z", with_line(g, "FIELDS", "FIELDS x y w"), "no field z"},
      {"x twice", with_line(g, "FIELDS", "FIELDS x x z"), "twice"},
      {"float label", "VERSION 0.7\nFIELDS x y z label\nSIZE 4 4 4 4\nTYPE F F F F\nWIDTH 1\n"
                      "HEIGHT 1\nPOINTS 1\nDATA ascii\n1 2 3 4\n", "integer TYPE"},
      {"ascii too few values", g.substr(0, g.size() - 6) + "40.5 50.5\n", "expected 3 values, found 2"},
      {"ascii too many values", g.substr(0, g.size() - 6) + "4 5 6 7\n", "expected 3 values, found 4"},
      {"ascii not a number", g.substr(0, g.size() - 6) + "4 five 6\n", "not a number"},
      {"ascii garbage after number", g.substr(0, g.size() - 6) + "4 5x 6\n", "not a number"},
      {"ascii truncated", g.substr(0, g.size() - 6), "truncated"},
      {"ascii huge claim",
       with_line(with_line(g, "WIDTH", "WIDTH 40000000"), "POINTS", "POINTS 40000000"), "truncated"},
      {"binary truncated", short_binary, "truncated binary data"},
      {"binary huge claim", huge_binary, "truncated binary data"},
      {"compressed no size header", pcd_header("x y z", "4 4 4", "F F F", "1 1 1", 2, 1,
                                               "binary_compressed") + std::string("\x05\0\0", 3), "truncated"},
      {"compressed uncompressed size mismatch", compressed_pcd(2, csz, 28, good_block), "uncompressed size"},
      {"compressed size beyond file", compressed_pcd(2, csz + 100, 24, good_block), "truncated"},
      {"compressed absurd size", compressed_pcd(40'000'000, 16, 1'280'000'000u, std::string(16, 'a'),
                                                "x y z _", "4 4 4 4", "F F F F", "1 1 1 5"), "limit"},
      {"compressed impossible ratio", compressed_pcd(1000, 10, 12000, std::string(10, '\0')), "impossible"},
      {"compressed zero size", compressed_pcd(2, 0, 24, ""), "impossible"},
      {"LZF corrupt", compressed_pcd(2, 4, 24, std::string("\xE0\xFF\xFF\xFF", 4)), "LZF decompression failed"},
      {"LZF too long output", compressed_pcd(1, csz, 12, good_block), "LZF"},
      {"LZF short output", compressed_pcd(2, 7, 24, lzf_literal(std::string(6, 'x'))), "decompressed to 6 bytes"},
  };
}

TEST_F(IoTest, MalformedPcdGivesOneLineError) {
  for (const BadCase& c : bad_pcds()) {
    SCOPED_TRACE(c.name);
    EXPECT_TRUE(is_error(sqpose::io::read_pcd(tmp_.write("bad.pcd", c.bytes)), c.keyword));
  }
}

TEST_F(IoTest, MissingFileAndDirectory) {
  EXPECT_TRUE(is_error(sqpose::io::read_pcd(tmp_.path("nope.pcd")), "No such file"));
  EXPECT_TRUE(is_error(sqpose::io::read_ply(tmp_.path("nope.ply")), "cannot open"));
  EXPECT_TRUE(is_error(sqpose::io::read_pcd(tmp_.dir().string()), "not a regular file"));
  // The codes say what the caller can do: the file is absent, or it is no cloud.
  const CloudResult absent = sqpose::io::read_pcd(tmp_.path("nope.pcd"));
  ASSERT_FALSE(absent.has_value());
  EXPECT_EQ(absent.error().code, sqpose::Errc::not_found);
  EXPECT_EQ(absent.error().sys_errno, ENOENT);
  EXPECT_EQ(error_text(absent.error()), tmp_.path("nope.pcd") + ": cannot open file: No such file or directory");
  const CloudResult dir = sqpose::io::read_pcd(tmp_.dir().string());
  ASSERT_FALSE(dir.has_value());
  EXPECT_EQ(dir.error().code, sqpose::Errc::invalid_argument);
}

TEST_F(IoTest, AnErrorBeyondTheContextKeepsWhatIsWrong) {
  // A path too long for the error's context: it loses its middle, the text keeps the
  // path's start, the file's name and what is wrong; the code is kept.
  const std::string name = std::string(200, 'n') + ".pcd";
  const std::string path = tmp_.path(name);
  const CloudResult r = sqpose::io::read_pcd(path);
  ASSERT_FALSE(r.has_value());
  EXPECT_EQ(r.error().code, sqpose::Errc::not_found);
  const std::string e = error_text(r.error());
  const std::string what = ": cannot open file: No such file or directory";
  EXPECT_EQ(e.size(), sqpose::capacity::kErrorContextChars) << e;
  EXPECT_EQ(e.substr(0, 20), path.substr(0, 20)) << e;
  EXPECT_NE(e.find("..."), std::string::npos) << e;
  EXPECT_EQ(e.substr(e.size() - what.size() - 8), "nnnn.pcd" + what) << e;
  // A text long by itself (here a write error naming the folder again) is cut at its end.
  const std::string dir = tmp_.path(std::string(120, 'd'));
  const sqpose::Status w = sqpose::io::write_pcd(dir + "/x.pcd", Cloud{});
  ASSERT_FALSE(w.ok());
  EXPECT_TRUE(w.context().truncated());
  EXPECT_EQ(error_text(w.error()).substr(0, 10), dir.substr(0, 10));
  EXPECT_NE(error_text(w.error()).find("/x.pcd: cannot create a temporary file"), std::string::npos)
      << error_text(w.error());
  // A path of up to 48 characters is never shortened.
  const CloudResult s = sqpose::io::read_cloud(tmp_.write("x.txt", "1 2 3\n"));
  ASSERT_FALSE(s.has_value());
  EXPECT_EQ(error_text(s.error()).rfind(tmp_.path("x.txt"), 0), 0u) << error_text(s.error());
}

const std::string kGoodPly =
    "ply\nformat ascii 1.0\nelement vertex 2\nproperty float x\nproperty float y\n"
    "property float z\nend_header\n1 2 3\n4 5 6\n";

std::vector<BadCase> bad_plys() {
  const std::string g = kGoodPly;
  const std::string bin_head =
      "ply\nformat binary_little_endian 1.0\nelement vertex 2\nproperty float x\n"
      "property float y\nproperty float z\nend_header\n";
  const std::string list_head =
      "ply\nformat binary_little_endian 1.0\nelement face 1\nproperty list char int idx\n"
      "element vertex 1\nproperty float x\nproperty float y\nproperty float z\nend_header\n";
  return {
      {"empty file", "", "empty"},
      {"bad magic", "plx\nformat ascii 1.0\n", "magic"},
      {"pcd given to read_ply", kGoodPcd, "magic"},
      {"missing format", with_line(g, "format", ""), "format"},
      {"unknown format", with_line(g, "format", "format binary_middle_endian 1.0"), "format"},
      {"format version", with_line(g, "format", "format ascii 2.0"), "format"},
      {"missing end_header", g.substr(0, g.find("end_header")), "end_header"},
      {"unknown header line", with_line(g, "end_header", "colour red\nend_header"), "unknown PLY header"},
      {"property before element", "ply\nformat ascii 1.0\nproperty float x\nend_header\n", "before any element"},
      {"unknown type", with_line(g, "property float z", "property float128 z"), "unknown PLY property type"},
      {"bad property line", with_line(g, "property float z", "property float"), "bad property"},
      {"float list count", with_line(g, "end_header", "property list float int idx\nend_header"), "integer"},
      {"no z", with_line(g, "property float z", "property float w"), "no property z"},
      {"z twice", with_line(g, "end_header", "property float z\nend_header"), "twice"},
      {"x is a list", with_line(g, "property float x", "property list uchar float x"), "list"},
      {"no vertex element", "ply\nformat ascii 1.0\nelement face 0\nend_header\n", "no element vertex"},
      {"negative count", with_line(g, "element", "element vertex -3"), "negative"},
      {"absurd count", with_line(g, "element", "element vertex 999999999999"), "limit"},
      {"count not an integer", with_line(g, "element", "element vertex 2.5"), "element"},
      {"ascii truncated", with_line(g, "element", "element vertex 3"), "truncated"},
      {"ascii huge claim", with_line(g, "element", "element vertex 40000000"), "truncated"},
      {"ascii too few values", g.substr(0, g.size() - 6) + "40.5 50.5\n", "too few values"},
      {"ascii too many values", g.substr(0, g.size() - 6) + "4 5 6 7\n", "too many values"},
      {"ascii not a number", g.substr(0, g.size() - 6) + "4 y 6\n", "not a number"},
      {"binary truncated", bin_head + std::string(20, '\0'), "truncated"},
      {"binary list truncated", list_head + std::string("\x7f\0\0\0\0", 5), "truncated"},
      {"binary negative list length", list_head + std::string("\xff", 1) + std::string(12, '\0'), "negative"},
      {"binary huge face count",
       with_line(list_head, "element face", "element face 4000000000") + std::string(64, '\0'), "truncated"},
  };
}

TEST_F(IoTest, MalformedPlyGivesOneLineError) {
  for (const BadCase& c : bad_plys()) {
    SCOPED_TRACE(c.name);
    EXPECT_TRUE(is_error(sqpose::io::read_ply(tmp_.write("bad.ply", c.bytes)), c.keyword));
  }
}

// ---------------------------------------------------------------------------------------
// Real captures, read in place.

class RealData : public ::testing::Test {
 protected:
  void SetUp() override {
    if (!fs::is_directory(SQPOSE_SHARED_DATA)) {
      GTEST_SKIP() << "the real captures are absent (SQPOSE_REAL_DATA_DIR): " << SQPOSE_SHARED_DATA;
    }
  }
  static std::string path(const char* rel) { return std::string(SQPOSE_SHARED_DATA) + "/" + rel; }
  static std::size_t finite(const Cloud& c) {
    return static_cast<std::size_t>(std::count_if(c.points.begin(), c.points.end(),
                                                  [](const Vec3f& p) { return sqpose::is_finite(p); }));
  }
};

TEST_F(RealData, MilkIsUnorganisedAndFinite) {
  const CloudResult r = sqpose::io::read_pcd(path("pcl_test/milk.pcd"));
  ASSERT_TRUE(r.has_value()) << error_text(r.error());
  EXPECT_EQ(r->points.size(), 13704u);
  EXPECT_EQ(r->width, 13704u);
  EXPECT_EQ(r->height, 1u);
  EXPECT_FALSE(r->organised());
  EXPECT_EQ(finite(*r), 13704u);
  EXPECT_TRUE(r->labels.empty());
  // Camera frame, in front of the sensor (SOURCES.md: scene depth 0.50-2.06 m).
  for (const Vec3f& p : r->points) ASSERT_TRUE(p.z() > 0.4f && p.z() < 2.1f) << p.transpose();
}

TEST_F(RealData, MosdTest0LabelsMatchTheDatasetDoc) {
  const CloudResult r = sqpose::io::read_cloud(path("mosd/test0.pcd"));
  ASSERT_TRUE(r.has_value()) << error_text(r.error());
  EXPECT_TRUE(r->organised());
  EXPECT_EQ(r->width, 640u);
  EXPECT_EQ(r->height, 480u);
  ASSERT_EQ(r->points.size(), 307200u);
  EXPECT_EQ(finite(*r), 189198u);
  ASSERT_EQ(r->labels.size(), 307200u);
  std::size_t table = 0;
  std::map<std::uint32_t, std::size_t> objects;
  for (std::uint32_t l : r->labels) {
    if (l >= 1 && l <= 9) ++table;
    if (l >= 20) ++objects[l / 10];
  }
  EXPECT_EQ(table, 162732u);
  EXPECT_EQ(objects, (std::map<std::uint32_t, std::size_t>{{2, 16630}, {3, 9836}}));
}

TEST_F(RealData, MilkSceneIsOrganised) {
  const CloudResult r = sqpose::io::read_pcd(path("pcl_test/milk_cartoon_all_small_clorox.pcd"));
  ASSERT_TRUE(r.has_value()) << error_text(r.error());
  EXPECT_TRUE(r->organised());
  EXPECT_EQ(r->width, 640u);
  EXPECT_EQ(r->height, 480u);
  ASSERT_EQ(r->points.size(), 307200u);
  EXPECT_EQ(finite(*r), 241407u);
}

// ---------------------------------------------------------------------------------------
// Fuzz: truncations and byte flips of valid files must give a value or an error, never a
// crash (run under -DSQPOSE_SANITIZE=ON to catch out-of-bounds reads).

void check_invariants(const CloudResult& r) {
  if (!r.has_value()) {
    ASSERT_FALSE(r.error().context.empty());
    return;
  }
  ASSERT_EQ(static_cast<std::uint64_t>(r->width) * r->height, r->points.size());
  ASSERT_TRUE(r->labels.empty() || r->labels.size() == r->points.size());
}

void fuzz(const TempDir& tmp, const std::string& name, const std::string& valid,
          CloudResult (*read)(const std::string&)) {
  std::mt19937 rng(20240611u);
  // Every truncation length (the files are small), each read back.
  for (std::size_t len = 0; len <= valid.size(); ++len) {
    SCOPED_TRACE("truncated to " + std::to_string(len));
    check_invariants(read(tmp.write(name, std::string_view(valid).substr(0, len))));
  }
  const CloudResult whole = read(tmp.write(name, valid));
  ASSERT_TRUE(whole.has_value()) << error_text(whole.error());
  // Random byte flips: 1-4 bytes replaced by random values or single bits flipped.
  std::uniform_int_distribution<std::size_t> pos(0, valid.size() - 1);
  for (int iter = 0; iter < 400; ++iter) {
    std::string b = valid;
    const int flips = 1 + iter % 4;
    for (int k = 0; k < flips; ++k) {
      const std::size_t at = pos(rng);
      b[at] = iter % 2 ? static_cast<char>(rng()) : static_cast<char>(b[at] ^ (1 << (rng() % 8)));
    }
    SCOPED_TRACE("flip iteration " + std::to_string(iter));
    check_invariants(read(tmp.write(name, b)));
  }
}

TEST_F(IoTest, FuzzTruncateAndFlip) {
  Cloud c;
  for (int i = 0; i < 40; ++i) {
    c.points.emplace_back(0.01f * static_cast<float>(i), i % 5 == 0 ? kNaN : 0.5f, 1.0f + 0.001f * static_cast<float>(i));
    c.labels.push_back(static_cast<std::uint32_t>(i / 10));
  }
  c.width = 8;
  c.height = 5;
  for (const char* mode : {"binary_compressed", "binary", "ascii"}) {
    SCOPED_TRACE(mode);
    const std::string p = tmp_.path(std::string("src_") + mode + ".pcd");
    ASSERT_TRUE(is_ok(sqpose::io::write_pcd(p, c, mode)));
    fuzz(tmp_, "fuzz.pcd", slurp(p), &sqpose::io::read_pcd);
  }
  for (bool binary : {true, false}) {
    SCOPED_TRACE(binary ? "ply binary" : "ply ascii");
    const std::string p = tmp_.path(binary ? "src_b.ply" : "src_a.ply");
    ASSERT_TRUE(is_ok(sqpose::io::write_ply(p, c.points, binary)));
    fuzz(tmp_, "fuzz.ply", slurp(p), &sqpose::io::read_ply);
  }
  // A PLY with list elements before and after the vertices, through read_cloud.
  std::string f =
      "ply\nformat binary_little_endian 1.0\nelement edge 2\nproperty list uchar int v\n"
      "property uchar w\nelement vertex 3\nproperty float x\nproperty float y\n"
      "property double z\nelement face 1\nproperty list uchar int vertex_indices\nend_header\n";
  for (int e = 0; e < 2; ++e) {
    put<std::uint8_t>(f, 2);
    put<std::int32_t>(f, 0);
    put<std::int32_t>(f, 1);
    put<std::uint8_t>(f, 9);
  }
  for (int v = 0; v < 3; ++v) {
    put<float>(f, 1.0f);
    put<float>(f, 2.0f);
    put<double>(f, 3.0);
  }
  put<std::uint8_t>(f, 3);
  for (int k = 0; k < 3; ++k) put<std::int32_t>(f, k);
  fuzz(tmp_, "fuzz_lists.ply", f, &sqpose::io::read_cloud);
}

}  // namespace
