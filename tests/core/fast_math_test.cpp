// SPDX-License-Identifier: BSD-3-Clause
#include "sqpose/core/math/fast_math.hpp"

#include <gtest/gtest.h>

#include <cmath>
#include <random>

namespace sqpose::fastmath {
namespace {

TEST(FastMath, DoubleExpLogMatchLibmToNearUlp) {
  std::mt19937_64 g(7);
  std::uniform_real_distribution<double> u(-700.0, 700.0);
  double worst_exp = 0, worst_log = 0;
  for (int i = 0; i < 200000; ++i) {
    const double v = u(g);
    worst_exp = std::max(worst_exp, std::abs(fast_exp(v) - std::exp(v)) / std::exp(v));
    const double x = std::exp(v);
    worst_log = std::max(worst_log, std::abs(fast_log(x) - v) / std::max(1.0, std::abs(v)));
  }
  EXPECT_LT(worst_exp, 1e-14);
  EXPECT_LT(worst_log, 1e-14);
}

TEST(FastMath, FloatExpLogAccurateToAFewUlp) {
  std::mt19937_64 g(8);
  std::uniform_real_distribution<float> u(-80.0f, 80.0f);
  double worst_exp = 0, worst_log = 0;
  for (int i = 0; i < 200000; ++i) {
    const float v = u(g);
    const double ref = std::exp(static_cast<double>(v));
    worst_exp = std::max(worst_exp, std::abs(fast_expf(v) - ref) / ref);
    const float x = std::exp(v);
    const double lref = std::log(static_cast<double>(x));
    worst_log = std::max(worst_log, std::abs(fast_logf(x) - lref) / std::max(1.0, std::abs(lref)));
  }
  EXPECT_LT(worst_exp, 5e-7);
  EXPECT_LT(worst_log, 5e-7);
}

TEST(FastMath, FloatLog1pOnTheUnitIntervalIsAccurateAndClamped) {
  // The kernels' log-sum-exp step: ln(1 + d) for d = e^-|a - b| in [0, 1].
  double worst = 0;
  for (int i = 0; i <= 100000; ++i) {
    const float d = static_cast<float>(i) / 100000.0f;
    const double ref = std::log1p(static_cast<double>(d));
    worst = std::max(worst, std::abs(fast_log1p_unitf(d) - ref));
  }
  EXPECT_LT(worst, 3e-7);
  EXPECT_EQ(fast_log1p_unitf(-1.0f), fast_log1p_unitf(0.0f));
  EXPECT_EQ(fast_log1p_unitf(5.0f), fast_log1p_unitf(1.0f));
  EXPECT_LT(std::abs(fast_log1p_unitf(0.0f)), 1e-7f);
}

TEST(FastMath, OutOfRangeInputsSaturateInsteadOfNaN) {
  EXPECT_TRUE(std::isfinite(fast_log(0.0)));
  EXPECT_TRUE(std::isfinite(fast_log(-1.0)));
  EXPECT_TRUE(std::isfinite(fast_exp(1e9)));
  EXPECT_GE(fast_exp(-1e9), 0.0);
  EXPECT_TRUE(std::isfinite(fast_logf(0.0f)));
  EXPECT_TRUE(std::isfinite(fast_expf(1e9f)));
  EXPECT_GE(fast_expf(-1e9f), 0.0f);
}

}  // namespace
}  // namespace sqpose::fastmath
