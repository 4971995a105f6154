// SPDX-License-Identifier: BSD-3-Clause
// What the tests of sqpose::io share: a temporary directory, byte builders for
// hand-made files, exact cloud comparison and the one-line error check.
#pragma once

#include <gtest/gtest.h>

#include <algorithm>
#include <atomic>
#include <bit>
#include <cmath>
#include <cstring>
#include <filesystem>
#include <fstream>
#include <iterator>
#include <limits>
#include <string>
#include <string_view>
#include <vector>

#include <unistd.h>

#include "sqpose/io/cloud_io.hpp"
#include "status_assert.hpp"

namespace sqpose::io_test {

namespace fs = std::filesystem;
using sqpose::Vec3f;
using sqpose::io::Cloud;
using CloudResult = sqpose::Result<Cloud>;
using sqpose::test::is_ok;
// The error's one-line text (sqpose::test::text; several tests name their file `text`).
inline std::string error_text(const sqpose::Error& e) { return sqpose::test::text(e); }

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

inline std::string slurp(const std::string& path) {
  std::ifstream f(path, std::ios::binary);
  return {std::istreambuf_iterator<char>(f), std::istreambuf_iterator<char>()};
}

template <typename T>
inline void put(std::string& s, T v) {
  s.append(reinterpret_cast<const char*>(&v), sizeof v);
}
template <typename T>
inline void put_be(std::string& s, T v) {
  char b[sizeof v];
  std::memcpy(b, &v, sizeof v);
  std::reverse(b, b + sizeof v);
  s.append(b, sizeof v);
}

// A valid LZF stream made only of literal runs (control byte = run length - 1, <= 31), so a
// test can build binary_compressed files without going through the writer under test.
inline std::string lzf_literal(std::string_view raw) {
  std::string out;
  for (std::size_t i = 0; i < raw.size(); i += 32) {
    const std::size_t n = std::min<std::size_t>(32, raw.size() - i);
    out += static_cast<char>(n - 1);
    out.append(raw.substr(i, n));
  }
  return out;
}

inline bool same_float(float a, float b) {
  return (std::isnan(a) && std::isnan(b)) ||
         std::bit_cast<std::uint32_t>(a) == std::bit_cast<std::uint32_t>(b);
}

inline ::testing::AssertionResult same_cloud(const Cloud& a, const Cloud& b) {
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
inline ::testing::AssertionResult is_error(const CloudResult& r, std::string_view keyword = "") {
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
inline std::string with_line(std::string text, std::string_view key, std::string_view line) {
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

inline std::string pcd_header(std::string_view fields, std::string_view size, std::string_view type,
                       std::string_view count, std::uint64_t width, std::uint64_t height,
                       std::string_view data) {
  return "# .PCD v0.7 - Point Cloud Data file format\nVERSION 0.7\nFIELDS " + std::string(fields) +
         "\nSIZE " + std::string(size) + "\nTYPE " + std::string(type) + "\nCOUNT " +
         std::string(count) + "\nWIDTH " + std::to_string(width) + "\nHEIGHT " +
         std::to_string(height) + "\nVIEWPOINT 0 0 0 1 0 0 0\nPOINTS " +
         std::to_string(width * height) + "\nDATA " + std::string(data) + "\n";
}

// Points that stress exactness: NaN, +-inf, -0, extremes, denormals.
inline std::vector<Vec3f> tricky_points() {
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

}  // namespace sqpose::io_test
