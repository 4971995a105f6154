// SPDX-License-Identifier: BSD-3-Clause
// sqpose::io: exact write/read round trips for every PCD DATA type and PLY, the writers'
// refusals, hand-written fixtures of each format and read_cloud's choice of reader.
#include <gtest/gtest.h>
#include <lzf.h>

#include <cerrno>
#include <cstdint>
#include <string>
#include <vector>

#include "io_test_support.hpp"

namespace sqpose::io_test {
namespace {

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

}  // namespace
}  // namespace sqpose::io_test
