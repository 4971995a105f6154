// SPDX-License-Identifier: BSD-3-Clause
// sqpose::io on bad files: a one-line error naming the file for every class of malformed
// PCD and PLY, missing files and directories, errors longer than their context, and a
// truncation / bit-flip fuzz loop (run under -DSQPOSE_SANITIZE=ON for out-of-bounds reads).
#include <gtest/gtest.h>

#include <cerrno>
#include <cstdint>
#include <random>
#include <string>
#include <vector>

#include "io_test_support.hpp"

namespace sqpose::io_test {
namespace {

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
}  // namespace sqpose::io_test
