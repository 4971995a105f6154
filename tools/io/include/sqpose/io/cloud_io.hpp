// SPDX-License-Identifier: BSD-3-Clause
// Point-cloud file readers and writers (PCD v0.6/v0.7, PLY 1.0) for the host tools.
// Readers never throw, never read out of bounds and return an error for any malformed
// file; writers replace the target atomically (temp file + rename). An error's text is
// one line naming the file, "<path>: <what is wrong>", held in its context
// (Error::context, detail ""; message() gives it). A text beyond the context's
// capacity::kErrorContextChars shortens a long path in its middle ("/data/.../x.pcd"),
// then is cut at its end ("..."). The codes: Errc::not_found (no
// such file), io (a read or write failed; sys_errno set), capacity_exceeded (beyond a
// reader's limit), invalid_argument (malformed content or a bad argument).
#pragma once

#include <cstdint>
#include <span>
#include <string>
#include <string_view>
#include <vector>

#include "sqpose/core/status.hpp"
#include "sqpose/core/types.hpp"

namespace sqpose::io {

/// Largest number of points a reader accepts; larger files are reported as an error.
inline constexpr std::uint64_t kMaxPoints = 50'000'000;

/// A point cloud as stored in a file.
struct Cloud {
  /// The points, in file order. Invalid (NaN) points are kept in place, so an organised
  /// cloud keeps its pixel grid.
  std::vector<Vec3f> points;
  /// PCD WIDTH; equals points.size() for an unorganised cloud. A writer treats
  /// width == 0 with height == 1 as "unorganised, width = points.size()".
  std::uint32_t width = 0;
  /// PCD HEIGHT; > 1 means organised, row-major, index = v * width + u.
  std::uint32_t height = 1;
  /// The PCD field "label" if the file has one (one per point), else empty.
  std::vector<std::uint32_t> labels;

  /// True for an organised (image-grid) cloud.
  bool organised() const { return height > 1; }
};

/// Reads a PCD file (DATA ascii, binary or binary_compressed). Needs fields x, y, z
/// (TYPE F, SIZE 4 or 8); reads an integer field "label" into Cloud::labels; skips the rest.
Result<Cloud> read_pcd(const std::string& path);

/// Reads the vertex positions of a PLY file (ascii, binary_little_endian or
/// binary_big_endian 1.0). x, y, z may have any PLY scalar type; other properties and
/// elements are skipped. The result is unorganised (width = points, height = 1).
Result<Cloud> read_ply(const std::string& path);

/// Reads a PCD or PLY file, chosen by extension (.pcd / .ply, any case) or, for any other
/// name, by the first bytes ("ply" or "# .PCD" / "VERSION").
Result<Cloud> read_cloud(const std::string& path);

/// Writes the points as a PLY file with float x, y, z (binary little-endian or ascii).
Status write_ply(const std::string& path, std::span<const Vec3f> points, bool binary = true);

/// Writes a PCD v0.7 file with fields x y z (F4) and, if cloud.labels is non-empty, label
/// (U4). `data` is "ascii", "binary" or "binary_compressed" (LZF, field by field).
Status write_pcd(const std::string& path, const Cloud& cloud, std::string_view data = "binary");

}  // namespace sqpose::io
