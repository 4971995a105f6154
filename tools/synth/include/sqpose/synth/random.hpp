// SPDX-License-Identifier: BSD-3-Clause
// A portable, seedable random source for the synthetic data: std::mt19937_64 (its output
// sequence is fixed by the C++ standard) with the uniform and Box–Muller normal transforms
// written out here, so a seed yields the same numbers with every standard library
// (the std::*_distribution algorithms are implementation-defined).
#pragma once

#include <cmath>
#include <cstdint>
#include <limits>
#include <numbers>
#include <random>

namespace sqpose::synth {

/// The SplitMix64 finaliser (Steele, Lea & Flood 2014): maps related seeds (0, 1, 2, ...)
/// to unrelated ones.
constexpr std::uint64_t mix_seed(std::uint64_t x) noexcept {
  x += 0x9E3779B97F4A7C15ull;
  x = (x ^ (x >> 30)) * 0xBF58476D1CE4E5B9ull;
  x = (x ^ (x >> 27)) * 0x94D049BB133111EBull;
  return x ^ (x >> 31);
}

/// The seed of sub-stream `stream` of `seed` (e.g. one per noise source, one per sample).
constexpr std::uint64_t derive_seed(std::uint64_t seed, std::uint64_t stream) noexcept {
  return mix_seed(mix_seed(seed) ^ mix_seed(~stream));
}

/// Draw `index` of the counter-based stream `key` (the SplitMix64 sequence of seed `key`):
/// uniform in [0, 1). For per-pixel draws whose values must not depend on which other
/// pixels drew.
constexpr double hashed_uniform(std::uint64_t key, std::uint64_t index) noexcept {
  return static_cast<double>(mix_seed(key + index * 0x9E3779B97F4A7C15ull) >> 11) * 0x1.0p-53;
}

/// Two independent standard normals from draws 2j and 2j + 1 of stream `key` (Box–Muller).
inline void hashed_normal_pair(std::uint64_t key, std::uint64_t j, double& g0, double& g1) {
  const double u1 = 1.0 - hashed_uniform(key, 2 * j);  // (0, 1]: log is finite
  const double u2 = hashed_uniform(key, 2 * j + 1);
  const double r = std::sqrt(-2.0 * std::log(u1));
  const double phi = 2.0 * std::numbers::pi * u2;
  g0 = r * std::cos(phi);
  g1 = r * std::sin(phi);
}

/// Deterministic random numbers: the same seed gives the same sequence on every platform.
class Rng {
 public:
  explicit Rng(std::uint64_t seed) : engine_(seed) {}

  /// The next raw 64-bit output of the engine.
  std::uint64_t next() { return engine_(); }

  /// Uniform in [0, 1), 53 random bits.
  double uniform() { return static_cast<double>(engine_() >> 11) * 0x1.0p-53; }

  /// Uniform in [lo, hi).
  double uniform(double lo, double hi) { return lo + (hi - lo) * uniform(); }

  /// Uniform integer in [0, n) for n > 0, unbiased (rejection).
  std::uint64_t below(std::uint64_t n) {
    const std::uint64_t limit = std::numeric_limits<std::uint64_t>::max() -
                                std::numeric_limits<std::uint64_t>::max() % n;
    std::uint64_t x = engine_();
    while (x >= limit) x = engine_();
    return x % n;
  }

  /// True with probability p.
  bool bernoulli(double p) { return uniform() < p; }

  /// Standard normal by the Box–Muller transform; the second value of each pair is kept
  /// for the next call.
  double normal() {
    if (has_spare_) {
      has_spare_ = false;
      return spare_;
    }
    const double u1 = 1.0 - uniform();  // (0, 1]: log is finite
    const double u2 = uniform();
    const double r = std::sqrt(-2.0 * std::log(u1));
    const double phi = 2.0 * std::numbers::pi * u2;
    spare_ = r * std::sin(phi);
    has_spare_ = true;
    return r * std::cos(phi);
  }

  /// Normal with the given mean and standard deviation.
  double normal(double mean, double sigma) { return mean + sigma * normal(); }

 private:
  std::mt19937_64 engine_;
  double spare_ = 0.0;
  bool has_spare_ = false;
};

}  // namespace sqpose::synth
