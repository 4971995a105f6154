// SPDX-License-Identifier: BSD-3-Clause
// Depth image readers: the 16-bit depth PNG (libpng) and raw Kinect PGM readers of
// tools/io, and what replay::DepthFileReplaySource (tools/replay) makes of a PNG, PGM or
// organised PCD file. The first input byte picks the format, the rest is the file; the
// readers take paths, so the file is written to a scratch file (tmpfs) per input.
// Invariants: an accepted image has width * height samples within its limits (PGM: each
// <= maxval, and <= 2047 when the byte order was detected as little-endian); a replayed
// file yields raw values in the Kinect's 0..2047, no more out-of-range pixels than
// pixels, fitted intrinsics finite and positive; every error is one line naming the file.
#include <unistd.h>

#include <array>
#include <cmath>
#include <cstdint>
#include <cstdio>
#include <optional>
#include <string>
#include <vector>

#include "fuzz_check.hpp"
#include "scratch.hpp"
#include "sqpose/hal/capacity.hpp"
#include "sqpose/replay/depth_file_replay_source.hpp"
#include "sqpose/io/image_io.hpp"

namespace {

bool one_line_naming(const std::string& e, const std::string& path) {
  return e.rfind(path, 0) == 0 && e.find('\n') == std::string::npos;
}

}  // namespace

extern "C" int LLVMFuzzerTestOneInput(const std::uint8_t* data, std::size_t size) {
  using namespace sqpose;
  if (size == 0) return 0;
  static constexpr const char* kNames[] = {"depth.png", "depth.pgm", "depth.pcd"};
  const int kind = data[0] % 3;
  const std::string path = fuzz::scratch_file(kNames[kind]);
  {
    std::FILE* f = std::fopen(path.c_str(), "wb");
    FUZZ_CHECK(f != nullptr);
    FUZZ_CHECK(std::fwrite(data + 1, 1, size - 1, f) == size - 1);
    FUZZ_CHECK(std::fclose(f) == 0);
  }

  if (kind != 2) {
    auto img = kind == 0 ? io::read_depth_png(path) : io::read_depth_pgm(path);
    if (img) {
      FUZZ_CHECK(img->width > 0 && img->height > 0);
      FUZZ_CHECK(std::uint64_t{img->width} * img->height <= io::kMaxImagePixels);
      FUZZ_CHECK(img->samples.size() == std::size_t{img->width} * img->height);
      if (kind == 1) {
        FUZZ_CHECK(img->maxval >= 256 && img->maxval <= 65535);
        for (std::uint16_t v : img->samples) {
          FUZZ_CHECK(v <= img->maxval);
          if (img->little_endian) FUZZ_CHECK(v <= 2047);
        }
      }
    } else {
      FUZZ_CHECK(one_line_naming(std::string(img.error().context.view()), path));
    }
  }

  // The replay source's view of the same file (PNG as millimetres).
  static replay::DepthFileReplaySource source([&] {
    replay::DepthFileReplaySource::Options o;
    o.files = {path};
    return o;
  }());
  static std::vector<std::uint16_t> raw(hal::capacity::kDepthPixels);
  std::optional<hal::DepthIntrinsics> fitted;
  auto r = source.read_file(path, raw, &fitted);
  ::unlink(path.c_str());
  if (!r) {
    FUZZ_CHECK(one_line_naming(std::string(r.error().context.view()), path));
    return 0;
  }
  FUZZ_CHECK(*r <= raw.size());
  for (std::uint16_t v : raw) FUZZ_CHECK(v <= hal::kRawDepthInvalid);
  if (fitted) {
    FUZZ_CHECK(std::isfinite(fitted->fx) && fitted->fx > 0);
    FUZZ_CHECK(std::isfinite(fitted->fy) && fitted->fy > 0);
    FUZZ_CHECK(std::isfinite(fitted->cx) && std::isfinite(fitted->cy));
  }
  return 0;
}
