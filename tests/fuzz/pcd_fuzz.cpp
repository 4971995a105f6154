// SPDX-License-Identifier: BSD-3-Clause
// PCD reader (tools/io): any bytes give a cloud or a one-line error, never a crash or an
// out-of-bounds read. Invariants of an accepted file: WIDTH * HEIGHT == points, labels
// absent or one per point; and what the writer makes of it (ascii, binary or
// binary_compressed, chosen by the input) reads back as the same cloud, bit for bit.
#include <unistd.h>

#include <cstdint>
#include <string_view>

#include "fuzz_check.hpp"
#include "io_roundtrip.hpp"
#include "io_util.hpp"

namespace {
constexpr std::size_t kMaxRoundTripPoints = 4096;  // keeps an input fast
}

extern "C" int LLVMFuzzerTestOneInput(const std::uint8_t* data, std::size_t size) {
  using namespace sqpose;
  const std::string_view bytes(reinterpret_cast<const char*>(data), size);
  auto r = io::detail::parse_pcd("fuzz.pcd", bytes);
  if (!r) {
    const std::string_view e = r.error().context.view();  // the error's one-line text
    FUZZ_CHECK(e.starts_with("fuzz.pcd: "));                // names the file
    FUZZ_CHECK(e.find('\n') == std::string_view::npos);   // one line
    return 0;
  }
  const io::Cloud& c = *r;
  FUZZ_CHECK(c.height >= 1);
  FUZZ_CHECK(std::uint64_t{c.width} * c.height == c.points.size());
  FUZZ_CHECK(c.labels.empty() || c.labels.size() == c.points.size());
  FUZZ_CHECK(c.points.size() <= io::kMaxPoints);

  if (c.points.size() > kMaxRoundTripPoints) return 0;
  static constexpr std::string_view kModes[] = {"ascii", "binary", "binary_compressed"};
  const std::string_view mode = kModes[size % 3];
  const std::string& path = fuzz::scratch_file("roundtrip.pcd");
  FUZZ_CHECK(io::write_pcd(path, c, mode).ok());
  auto back = io::read_pcd(path);
  ::unlink(path.c_str());
  FUZZ_CHECK(back.has_value());
  FUZZ_CHECK(back->width == c.width && back->height == c.height);
  FUZZ_CHECK(fuzz::same_points(*back, c));
  FUZZ_CHECK(back->labels == c.labels);
  return 0;
}
