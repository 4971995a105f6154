// SPDX-License-Identifier: BSD-3-Clause
// Prints frames encoded by our codec, one JSON object per line: the identifier, the eight
// bytes and every DBC signal's physical value as our decoder reads it. dbc_check.cjs
// decodes the same bytes with an independent DBC decoder (npm candied) and compares.
// Frames: every message kind with seeded random field values, plus extremes.
//
//   sqpose_protocol_dbc_vectors [COUNT_PER_KIND] [SEED]
#include <cstdio>
#include <cstdlib>
#include <numbers>
#include <random>

#include "dbc_signals.hpp"

using namespace sqpose;
using namespace sqpose::protocol;

namespace {

void emit(const MessageIds& ids, const CanFrame& f) {
  auto m = decode(ids, f);
  if (!m) {
    std::fprintf(stderr, "our decoder refused a frame it encoded\n");
    std::exit(1);
  }
  std::printf("{\"id\":%u,\"data\":[", f.id);
  for (int i = 0; i < 8; ++i) std::printf("%s%u", i ? "," : "", f.data[static_cast<std::size_t>(i)]);
  std::printf("],\"signals\":{");
  bool first = true;
  for (const auto& [name, v] : test::dbc_signals(f, *m)) {
    std::printf("%s\"%s\":%.9g", first ? "" : ",", name.c_str(), v);
    first = false;
  }
  std::printf("}}\n");
}

}  // namespace

int main(int argc, char** argv) {
  const int n = argc > 1 ? std::atoi(argv[1]) : 200;
  std::mt19937_64 rng(argc > 2 ? std::strtoull(argv[2], nullptr, 10) : 1);
  auto u8 = [&] { return static_cast<std::uint8_t>(rng() & 0xFF); };
  auto uni = [&](double lo, double hi) { return std::uniform_real_distribution<double>(lo, hi)(rng); };
  const MessageIds ids;
  const double deg = std::numbers::pi / 180.0;
  for (int i = 0; i < n; ++i) {
    PoseRequest r{u8(), static_cast<Command>(rng() % 6), u8(), static_cast<FrameSel>(rng() % 2),
                  static_cast<SelectMode>(rng() % 3), static_cast<std::uint16_t>(rng())};
    emit(ids, encode(ids, r, u8() & 0x0F));
    Alive a{static_cast<ArmState>(rng() % 5), (rng() & 1) != 0, (rng() & 1) != 0};
    emit(ids, encode(ids, a, u8() & 0x0F));
    StatusMsg s{static_cast<std::uint8_t>(u8() & 0x0F), u8(), static_cast<RequestState>(rng() % 11),
                static_cast<ModuleState>(rng() % 4), static_cast<std::uint8_t>(u8() & 0x0F),
                static_cast<std::uint8_t>(rng() % 201), u8(), u8()};
    emit(ids, encode(ids, s, u8() & 0x0F));
    ObjectResult o;
    o.position = Vec3d(uni(-8.19, 8.19), uni(-8.19, 8.19), uni(-8.19, 8.19));
    o.rpy = Vec3d(uni(-180, 180) * deg, uni(-90, 90) * deg, uni(-180, 180) * deg);
    o.semi_axes = Vec3d(uni(0, 6.5), uni(0, 6.5), uni(0, 6.5));
    o.e1 = uni(0, 2.55);
    o.e2 = uni(0, 2.55);
    o.fit_rms = uni(0, 0.0255);
    o.objects_seen = u8();
    o.points_used = static_cast<std::uint16_t>(rng());
    if (i == 0) {  // extremes: saturation at both ends
      o.position = Vec3d(-100, 100, 0);
      o.semi_axes = Vec3d(0, 100, 0.0001);
      o.e1 = 0;
      o.e2 = 9;
    }
    const std::uint8_t c[4] = {static_cast<std::uint8_t>(u8() & 0x0F), static_cast<std::uint8_t>(u8() & 0x0F),
                               static_cast<std::uint8_t>(u8() & 0x0F), static_cast<std::uint8_t>(u8() & 0x0F)};
    for (const CanFrame& f : encode_result(ids, o, static_cast<std::uint8_t>(u8() & 0x0F), c)) emit(ids, f);
  }
  return 0;
}
