// SPDX-License-Identifier: BSD-3-Clause
// Depth-image readers and a colour PNG writer for the host tools: 16-bit greyscale PNG
// (depth in mm, or TUM RGB-D's x5000) and 16-bit binary PGM as libfreenect/fakenect and
// the NYU toolbox write it (raw Kinect v1 disparity, little-endian despite the format's
// big-endian rule), via Debian's libpng. Readers never throw and never read out of
// bounds; any malformed file gives an error whose text (its context, as in cloud_io.hpp)
// is one line naming it. The writer replaces its target atomically.
#pragma once

#include <cstddef>
#include <cstdint>
#include <span>
#include <string>
#include <vector>

#include "sqpose/core/status.hpp"

namespace sqpose::io {

/// Largest image a reader accepts (width * height); larger files are an error.
inline constexpr std::uint64_t kMaxImagePixels = 64u * 1024u * 1024u;

/// A 16-bit single-channel image as stored in a file, row-major (index v * width + u).
struct DepthImageFile {
  std::uint32_t width = 0;
  std::uint32_t height = 0;
  std::vector<std::uint16_t> samples;
  std::uint32_t maxval = 65535;  ///< PGM maxval (65535 for PNG)
  bool little_endian = false;    ///< PGM: the samples were stored little-endian
  /// PGM, little-endian: samples beyond 11 bits (damaged), stored as 2047 (no reading).
  std::size_t damaged_samples = 0;
};

/// Reads a 16-bit greyscale PNG (colour type 0, bit depth 16). Other PNGs (8-bit, colour,
/// alpha, palette) are refused: they do not hold depth.
Result<DepthImageFile> read_depth_png(const std::string& path);

/// Reads a binary PGM (P5) with maxval 256..65535 (two bytes per sample). The byte order
/// is taken from the data: little-endian when all but at most one sample in a thousand
/// read that way are <= 2047 (the Kinect's 11-bit range, as libfreenect writes it) and
/// more samples fit 11 bits read so than big-endian; otherwise big-endian as the PGM
/// specification says. In a little-endian frame the samples beyond 11 bits are damaged:
/// they read as 2047 (no reading) and are counted in damaged_samples. Samples above
/// maxval are an error.
Result<DepthImageFile> read_depth_pgm(const std::string& path);

/// Reads a depth image chosen by extension (.png, .pgm, any case).
Result<DepthImageFile> read_depth_image(const std::string& path);

/// Writes an 8-bit RGB PNG (rgb holds width * height * 3 bytes).
Status write_png_rgb(const std::string& path, std::uint32_t width, std::uint32_t height,
                     std::span<const std::uint8_t> rgb);

}  // namespace sqpose::io
