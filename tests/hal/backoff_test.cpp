// SPDX-License-Identifier: BSD-3-Clause
// Backoff: the first retry after the minimum delay, doubling to the maximum, reset by a
// success, on a ManualClock's time.
#include "sqpose/hal/backoff.hpp"

#include <gtest/gtest.h>

namespace sqpose::hal {
namespace {

constexpr MonoNs kMin = 100 * kNsPerMs, kMax = 3'200 * kNsPerMs;

TEST(Backoff, IsDueUntilTheFirstFailure) {
  Backoff b(kMin, kMax);
  EXPECT_TRUE(b.due(0));
  EXPECT_EQ(b.delay_ns(), 0);
  EXPECT_EQ(b.next_ns(), 0);
}

TEST(Backoff, DoublesFromTheMinimumUpToTheMaximum) {
  ManualClock clock(5 * kNsPerMs);
  Backoff b(kMin, kMax);
  const MonoNs expected[] = {100, 200, 400, 800, 1'600, 3'200, 3'200, 3'200};
  for (MonoNs ms : expected) {
    const MonoNs now = clock.now_ns();
    EXPECT_EQ(b.fail(now), ms * kNsPerMs);
    EXPECT_EQ(b.next_ns(), now + ms * kNsPerMs);
    EXPECT_FALSE(b.due(now));
    EXPECT_FALSE(b.due(b.next_ns() - 1));
    EXPECT_TRUE(b.due(b.next_ns()));
    clock.advance_ns(b.delay_ns());
  }
}

TEST(Backoff, ResetStartsOverButKeepsTheRetryTime) {
  Backoff b(kMin, kMax);
  (void)b.fail(0);
  (void)b.fail(0);
  EXPECT_EQ(b.delay_ns(), 2 * kMin);
  b.reset();
  EXPECT_EQ(b.delay_ns(), 0);
  EXPECT_EQ(b.next_ns(), 2 * kMin);
  EXPECT_EQ(b.fail(1'000), kMin);
}

TEST(Backoff, RetryAtMakesARetryDueThenAndKeepsTheDelay) {
  Backoff b(kMin, kMax);
  (void)b.fail(0);
  (void)b.fail(kMin);
  b.retry_at(kMin + 1);
  EXPECT_TRUE(b.due(kMin + 1));
  EXPECT_EQ(b.fail(kMin + 1), 4 * kMin);
}

TEST(Backoff, AMaximumBelowTheMinimumCapsEveryRetryButTheFirst) {
  Backoff b(kMin, kMin / 2);
  EXPECT_EQ(b.fail(0), kMin);
  EXPECT_EQ(b.fail(0), kMin / 2);
  EXPECT_EQ(b.max_ns(), kMin / 2);
}

}  // namespace
}  // namespace sqpose::hal
