// SPDX-License-Identifier: BSD-3-Clause
// Runs one fuzz target (its LLVMFuzzerTestOneInput) over every committed input: the seed
// corpus (corpus/NAME) and the inputs that once crashed it (regressions/NAME). A crash or
// a violated invariant (FUZZ_CHECK aborts) fails the test, so fixed bugs stay fixed in the
// normal suite, built by g++ or under the asan preset, without clang or libFuzzer.
#include <gtest/gtest.h>

#include <algorithm>
#include <cstdint>
#include <filesystem>
#include <fstream>
#include <iterator>
#include <string>
#include <vector>

extern "C" int LLVMFuzzerTestOneInput(const std::uint8_t* data, std::size_t size);
extern "C" int LLVMFuzzerInitialize(int* argc, char*** argv) __attribute__((weak));

namespace {

namespace fs = std::filesystem;

std::vector<fs::path> inputs(const char* kind) {
  std::vector<fs::path> out;
  const fs::path dir = fs::path(SQPOSE_FUZZ_DIR) / kind / SQPOSE_FUZZ_NAME;
  if (!fs::is_directory(dir)) return out;
  for (const auto& e : fs::directory_iterator(dir)) {
    if (e.is_regular_file() && e.path().filename().string().front() != '.') out.push_back(e.path());
  }
  std::sort(out.begin(), out.end());
  return out;
}

void replay(const std::vector<fs::path>& files) {
  if (LLVMFuzzerInitialize) {
    int argc = 0;
    char** argv = nullptr;
    LLVMFuzzerInitialize(&argc, &argv);
  }
  for (const fs::path& f : files) {
    SCOPED_TRACE(f.string());
    std::ifstream in(f, std::ios::binary);
    ASSERT_TRUE(in) << "cannot read " << f;
    const std::vector<char> bytes((std::istreambuf_iterator<char>(in)), std::istreambuf_iterator<char>());
    LLVMFuzzerTestOneInput(reinterpret_cast<const std::uint8_t*>(bytes.data()), bytes.size());
  }
}

TEST(SQPOSE_FUZZ_SUITE, SeedCorpus) {
  const auto files = inputs("corpus");
  ASSERT_FALSE(files.empty()) << "no seed corpus for " << SQPOSE_FUZZ_NAME;
  replay(files);
}

TEST(SQPOSE_FUZZ_SUITE, Regressions) {
  const auto files = inputs("regressions");
  if (files.empty()) GTEST_SKIP() << "no regression inputs for " << SQPOSE_FUZZ_NAME;
  replay(files);
}

TEST(SQPOSE_FUZZ_SUITE, EmptyAndTinyInputs) {
  const std::uint8_t bytes[4] = {0, 0xFF, 0x7F, 0x80};
  for (std::size_t n = 0; n <= sizeof bytes; ++n) LLVMFuzzerTestOneInput(bytes, n);
}

}  // namespace
