// SPDX-License-Identifier: BSD-3-Clause
// FUZZ_CHECK: an invariant of a fuzz target. A violation prints what failed and aborts, so
// libFuzzer saves the input as a crash and the replay test (replay_main.cpp) fails.
#pragma once

#include <cstdio>
#include <cstdlib>

#define FUZZ_CHECK(cond)                                                              \
  do {                                                                                \
    if (!(cond)) {                                                                    \
      std::fprintf(stderr, "%s:%d: fuzz invariant violated: %s\n", __FILE__, __LINE__, \
                   #cond);                                                            \
      std::abort();                                                                   \
    }                                                                                 \
  } while (0)

/// Reads fixed-size values off the front of the fuzz input (zeros once it runs out).
class FuzzInput {
 public:
  FuzzInput(const unsigned char* data, std::size_t size) : p_(data), n_(size) {}
  std::size_t remaining() const { return n_; }
  const unsigned char* data() const { return p_; }
  unsigned char byte() {
    if (n_ == 0) return 0;
    --n_;
    return *p_++;
  }
  unsigned u16() { return byte() | (unsigned{byte()} << 8); }
  unsigned u32() { return u16() | (u16() << 16); }
  /// Up to `max` bytes (fewer at the end).
  std::size_t take(std::size_t max, const unsigned char*& out) {
    const std::size_t k = max < n_ ? max : n_;
    out = p_;
    p_ += k;
    n_ -= k;
    return k;
  }

 private:
  const unsigned char* p_;
  std::size_t n_;
};
