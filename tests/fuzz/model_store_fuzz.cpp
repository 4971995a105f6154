// SPDX-License-Identifier: BSD-3-Clause
// The LEARN model-slot file (firmware_app/src/model_store.cpp). ModelStore reads a path,
// so the input is written to a scratch file per run. Byte 0: bit 0 set = append a correct
// header and checksum around the rest (so the fuzzer reaches the line parser, which a
// torn or edited file never does), else the rest is the file as is.
// Invariants: a file that fails to load leaves the store empty and says why in one line
// naming the file; a loaded store has models only in slots 1..15, with finite semi-axes;
// storing a model (LEARN) into a store loaded from any accepted file either fails cleanly
// (nothing changes in memory or on disk) or writes a file that loads back to the same
// models (to the file's printed precision), and never leaves its temporary file behind.
#include <sys/stat.h>
#include <unistd.h>

#include <cmath>
#include <cstdint>
#include <cstdio>
#include <fstream>
#include <sstream>
#include <string>

#include "fuzz_check.hpp"
#include "scratch.hpp"
#include "sqpose/app/model_store.hpp"

namespace {

std::uint32_t fnv1a(const std::string& s) {
  std::uint32_t h = 2166136261u;
  for (unsigned char c : s) {
    h ^= c;
    h *= 16777619u;
  }
  return h;
}

void write(const std::string& path, const std::string& bytes) {
  std::FILE* f = std::fopen(path.c_str(), "wb");
  FUZZ_CHECK(f != nullptr);
  FUZZ_CHECK(std::fwrite(bytes.data(), 1, bytes.size(), f) == bytes.size());
  FUZZ_CHECK(std::fclose(f) == 0);
}

std::string read(const std::string& path) {
  std::ifstream in(path, std::ios::binary);
  std::stringstream ss;
  ss << in.rdbuf();
  return ss.str();
}

bool close(double a, double b) {
  if (std::isnan(a) || std::isnan(b)) return std::isnan(a) && std::isnan(b);
  if (std::isinf(a) || std::isinf(b)) return a == b;
  return std::abs(a - b) <= 1e-6 * (1 + std::abs(a)) + 1e-6;
}

}  // namespace

extern "C" int LLVMFuzzerTestOneInput(const std::uint8_t* data, std::size_t size) {
  using namespace sqpose;
  if (size == 0) return 0;
  std::string body(reinterpret_cast<const char*>(data + 1), size - 1);
  if (data[0] & 1) {
    body = "sqpose-models 1\n" + body;
    char end[32];
    std::snprintf(end, sizeof end, "end %08x\n", fnv1a(body));
    body += end;
  }
  const std::string path = fuzz::scratch_file("models.txt");
  write(path, body);

  app::ModelStore store(path, app::ModelStore::kMaxSlots);
  const Status s = store.load();
  if (!s.ok()) {
    FUZZ_CHECK(s.context().view().rfind(path, 0) == 0);
    for (int k = 0; k <= app::ModelStore::kMaxSlots + 1; ++k) FUZZ_CHECK(!store.slot(k).used);
    ::unlink(path.c_str());
    return 0;
  }
  FUZZ_CHECK(!store.slot(0).used && !store.slot(app::ModelStore::kMaxSlots + 1).used);
  for (int k = 1; k <= app::ModelStore::kMaxSlots; ++k) {
    const app::Model& m = store.slot(k);
    if (!m.used) continue;
    FUZZ_CHECK(m.semi_axes.allFinite() && m.semi_axes.minCoeff() > 0);
    FUZZ_CHECK(std::isfinite(m.e1) && m.e1 > 0 && std::isfinite(m.e2) && m.e2 > 0);
  }

  // LEARN into slot k (from the input's length) a plausible model.
  const int k = 1 + static_cast<int>(size % app::ModelStore::kMaxSlots);
  app::Model m;
  m.semi_axes = Vec3d(0.05, 0.03, 0.1);
  m.e1 = 0.5;
  m.e2 = 1.0;
  const std::string before = read(path);
  app::Model expected[app::ModelStore::kMaxSlots + 1];
  for (int j = 1; j <= app::ModelStore::kMaxSlots; ++j) expected[j] = store.slot(j);
  const Status st = store.store(k, m);
  struct stat sb {};
  FUZZ_CHECK(::stat((path + ".tmp").c_str(), &sb) != 0);  // no temporary left behind
  if (!st.ok()) {
    FUZZ_CHECK(read(path) == before);
    for (int j = 1; j <= app::ModelStore::kMaxSlots; ++j) {
      FUZZ_CHECK(store.slot(j).used == expected[j].used);
    }
    ::unlink(path.c_str());
    return 0;
  }
  expected[k] = m;
  expected[k].used = true;
  expected[k].semi_axes = app::sorted_axes(m.semi_axes);
  app::ModelStore back(path, app::ModelStore::kMaxSlots);
  FUZZ_CHECK(back.load().ok());
  for (int j = 1; j <= app::ModelStore::kMaxSlots; ++j) {
    const app::Model& a = back.slot(j);
    const app::Model& b = expected[j];
    FUZZ_CHECK(a.used == b.used);
    if (!a.used) continue;
    for (int c = 0; c < 3; ++c) FUZZ_CHECK(close(a.semi_axes[c], b.semi_axes[c]));
    FUZZ_CHECK(close(a.e1, b.e1) || std::abs(a.e1 - b.e1) <= 1e-4 * (1 + std::abs(b.e1)));
    FUZZ_CHECK(close(a.e2, b.e2) || std::abs(a.e2 - b.e2) <= 1e-4 * (1 + std::abs(b.e2)));
  }
  ::unlink(path.c_str());
  return 0;
}
