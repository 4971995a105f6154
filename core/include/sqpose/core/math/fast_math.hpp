// SPDX-License-Identifier: BSD-3-Clause
// Branch-free double exp/log for the per-point kernels. Written with integer bit
// manipulation and polynomials only, so g++ vectorises loops that call them on any target
// (x86-64 SSE2, aarch64 NEON) without libmvec. Results are bit-identical across x86-64
// builds; on aarch64 g++ fuses a * b + c into FMA even in ISO C++ mode, so they differ
// there in the last bits (the accuracy tests pass unchanged under qemu). Accuracy: relative error below 1e-14 over the ranges the fits use
// (tested against std::exp/std::log). Inputs outside the range are clamped, never NaN:
// fast_log(x <= 0) returns about -745 (log of the smallest double), fast_exp saturates.
#pragma once

#include <bit>
#include <cstdint>

namespace sqpose::fastmath {

/// e^x for x in about [-708, 709]; inputs outside are clamped.
inline double fast_exp(double x) noexcept {
  constexpr double kLog2e = 1.4426950408889634;
  constexpr double kLn2Hi = 0.6931471803691238;   // ln 2 split in two for exact reduction
  constexpr double kLn2Lo = 1.9082149292705877e-10;
  constexpr double kShift = 6755399441055744.0;   // 1.5 * 2^52: rounds to an integer
  x = x < -708.0 ? -708.0 : x;
  x = x > 709.0 ? 709.0 : x;
  const double kd = (x * kLog2e + kShift) - kShift;  // round(x / ln 2)
  const double r = (x - kd * kLn2Hi) - kd * kLn2Lo;  // |r| <= ln2 / 2
  // Taylor to degree 12 on |r| <= 0.347: truncation below 2e-16.
  double p = 1.0 / 479001600.0;
  p = p * r + 1.0 / 39916800.0;
  p = p * r + 1.0 / 3628800.0;
  p = p * r + 1.0 / 362880.0;
  p = p * r + 1.0 / 40320.0;
  p = p * r + 1.0 / 5040.0;
  p = p * r + 1.0 / 720.0;
  p = p * r + 1.0 / 120.0;
  p = p * r + 1.0 / 24.0;
  p = p * r + 1.0 / 6.0;
  p = p * r + 0.5;
  p = p * r + 1.0;
  p = p * r + 1.0;
  // 2^k from the integer sitting in the low mantissa bits of (kd + kShift).
  const std::int64_t k = std::bit_cast<std::int64_t>(kd + kShift) - std::bit_cast<std::int64_t>(kShift);
  return p * std::bit_cast<double>((k + 1023) << 52);
}

/// ln x for finite x > 0 (normal numbers); x <= 0 or subnormal gives about -745.
inline double fast_log(double x) noexcept {
  constexpr double kLn2 = 0.6931471805599453;
  constexpr double kSqrt2 = 1.4142135623730951;
  constexpr double kMinNormal = 2.2250738585072014e-308;
  x = x < kMinNormal ? kMinNormal : x;
  const std::uint64_t bits = std::bit_cast<std::uint64_t>(x);
  // Exponent as a double without an int64 -> double conversion (not vectorisable on
  // SSE2/AVX2): put the biased exponent into the mantissa of 2^52 and subtract.
  const std::uint64_t ebits = bits >> 52;
  double e = std::bit_cast<double>(ebits | 0x4330000000000000ULL) - (4503599627370496.0 + 1023.0);
  double m = std::bit_cast<double>((bits & 0x000FFFFFFFFFFFFFULL) | 0x3FF0000000000000ULL);  // [1, 2)
  const bool big = m > kSqrt2;
  m = big ? m * 0.5 : m;   // m in [sqrt(1/2), sqrt(2)]
  e = big ? e + 1.0 : e;
  // ln m = 2 atanh(s), s = (m - 1) / (m + 1), |s| <= 0.1716: odd series to s^19.
  const double s = (m - 1.0) / (m + 1.0);
  const double s2 = s * s;
  double p = 1.0 / 19.0;
  p = p * s2 + 1.0 / 17.0;
  p = p * s2 + 1.0 / 15.0;
  p = p * s2 + 1.0 / 13.0;
  p = p * s2 + 1.0 / 11.0;
  p = p * s2 + 1.0 / 9.0;
  p = p * s2 + 1.0 / 7.0;
  p = p * s2 + 1.0 / 5.0;
  p = p * s2 + 1.0 / 3.0;
  p = p * s2 + 1.0;
  return 2.0 * s * p + e * kLn2;
}

/// e^x in float for x in about [-87, 88] (clamped outside); relative error below 3e-7.
inline float fast_expf(float x) noexcept {
  constexpr float kLog2e = 1.44269504f;
  constexpr float kLn2Hi = 0.693359375f;  // exact in 10 bits
  constexpr float kLn2Lo = -2.12194440e-4f;
  constexpr float kShift = 12582912.0f;   // 1.5 * 2^23
  x = x < -87.0f ? -87.0f : x;
  x = x > 88.0f ? 88.0f : x;
  const float kf = (x * kLog2e + kShift) - kShift;
  const float r = (x - kf * kLn2Hi) - kf * kLn2Lo;
  float p = 1.0f / 5040.0f;
  p = p * r + 1.0f / 720.0f;
  p = p * r + 1.0f / 120.0f;
  p = p * r + 1.0f / 24.0f;
  p = p * r + 1.0f / 6.0f;
  p = p * r + 0.5f;
  p = p * r + 1.0f;
  p = p * r + 1.0f;
  const std::int32_t k = std::bit_cast<std::int32_t>(kf + kShift) - std::bit_cast<std::int32_t>(kShift);
  return p * std::bit_cast<float>((k + 127) << 23);
}

namespace detail {
/// ln(2^e m) for m in [1, 2) (or [sqrt(1/2), sqrt(2)]) and a small integer e, in float.
inline float log_reduced(float m, float e) noexcept {
  constexpr float kLn2 = 0.693147181f;
  constexpr float kSqrt2 = 1.41421356f;
  const bool big = m > kSqrt2;
  m = big ? m * 0.5f : m;
  e = big ? e + 1.0f : e;
  const float s = (m - 1.0f) / (m + 1.0f);
  const float s2 = s * s;
  float p = 1.0f / 11.0f;
  p = p * s2 + 1.0f / 9.0f;
  p = p * s2 + 1.0f / 7.0f;
  p = p * s2 + 1.0f / 5.0f;
  p = p * s2 + 1.0f / 3.0f;
  p = p * s2 + 1.0f;
  return 2.0f * s * p + e * kLn2;
}
}  // namespace detail

/// ln x in float for finite x > 0; x <= 0 or subnormal gives about -87.3. Absolute error
/// below 2e-7 (relative below 3e-7 away from x = 1).
inline float fast_logf(float x) noexcept {
  constexpr float kMinNormal = 1.17549435e-38f;
  x = x < kMinNormal ? kMinNormal : x;
  const std::int32_t bits = std::bit_cast<std::int32_t>(x);
  const float e = static_cast<float>((bits >> 23) - 127);
  const float m = std::bit_cast<float>((bits & 0x007FFFFF) | 0x3F800000);
  return detail::log_reduced(m, e);
}

/// ln(1 + d) in float for d in [0, 1] (clamped there): the log-sum-exp step of the
/// kernels, without the exponent extraction. Absolute error below 2e-7.
inline float fast_log1p_unitf(float d) noexcept {
  d = d < 0.0f ? 0.0f : d;
  d = d > 1.0f ? 1.0f : d;
  return detail::log_reduced(1.0f + d, 0.0f);
}

}  // namespace sqpose::fastmath
