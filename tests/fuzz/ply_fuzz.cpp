// SPDX-License-Identifier: BSD-3-Clause
// PLY reader (tools/io): any bytes give a cloud or a one-line error naming the file.
// Invariants of an accepted file: an unorganised cloud (width = points, height 1) within
// the point limit; and what the writer makes of it (binary or ascii) reads back as the
// same points, bit for bit.
#include <unistd.h>

#include <cstdint>
#include <string_view>

#include "fuzz_check.hpp"
#include "io_roundtrip.hpp"
#include "io_util.hpp"

namespace {
constexpr std::size_t kMaxRoundTripPoints = 4096;
}

extern "C" int LLVMFuzzerTestOneInput(const std::uint8_t* data, std::size_t size) {
  using namespace sqpose;
  const std::string_view bytes(reinterpret_cast<const char*>(data), size);
  auto r = io::detail::parse_ply("fuzz.ply", bytes);
  if (!r) {
    FUZZ_CHECK(r.error().context.view().starts_with("fuzz.ply: "));
    FUZZ_CHECK(r.error().context.view().find('\n') == std::string_view::npos);
    return 0;
  }
  const io::Cloud& c = *r;
  FUZZ_CHECK(c.height == 1 && c.width == c.points.size());
  FUZZ_CHECK(c.labels.empty());
  FUZZ_CHECK(c.points.size() <= io::kMaxPoints);

  if (c.points.size() > kMaxRoundTripPoints) return 0;
  const bool binary = size % 2 == 0;
  const std::string& path = fuzz::scratch_file("roundtrip.ply");
  FUZZ_CHECK(io::write_ply(path, c.points, binary).ok());
  auto back = io::read_ply(path);
  ::unlink(path.c_str());
  FUZZ_CHECK(back.has_value());
  FUZZ_CHECK(fuzz::same_points(*back, c));
  return 0;
}
