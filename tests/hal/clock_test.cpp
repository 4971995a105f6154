// SPDX-License-Identifier: BSD-3-Clause
// remaining_ms (rounded up, never negative, capped) and UniqueFd's closers.
#include "sqpose/hal/clock.hpp"

#include <fcntl.h>
#include <unistd.h>

#include <gtest/gtest.h>

#include "sqpose/hal/unique_fd.hpp"

namespace sqpose::hal {
namespace {

TEST(RemainingMs, RoundsUpSoAPollNeverWakesEarly) {
  ManualClock clock(1'000);
  EXPECT_EQ(remaining_ms(clock, 1'000 + kNsPerMs), 1);
  EXPECT_EQ(remaining_ms(clock, 1'000 + kNsPerMs + 1), 2);
  EXPECT_EQ(remaining_ms(clock, 1'001), 1);
}

TEST(RemainingMs, IsZeroOnceTheDeadlinePassed) {
  ManualClock clock(10 * kNsPerMs);
  EXPECT_EQ(remaining_ms(clock, 10 * kNsPerMs), 0);
  EXPECT_EQ(remaining_ms(clock, 0), 0);
}

TEST(RemainingMs, IsAtMostAMinute) {
  ManualClock clock;
  EXPECT_EQ(remaining_ms(clock, 3'600'000 * kNsPerMs), 60'000);
  EXPECT_EQ(remaining_ms(clock, 60'000 * kNsPerMs), 60'000);
}

class CountingCloser final : public FdCloser {
 public:
  int close(int fd) override {
    last = fd;
    ++closes;
    return 0;
  }
  int closes = 0;
  int last = -1;
};

TEST(UniqueFd, ClosesThroughItsCloserOnceWhereverItMoves) {
  CountingCloser closer;
  {
    UniqueFd a(1234, closer);  // not a descriptor of this process: only the closer sees it
    UniqueFd b(std::move(a));
    EXPECT_FALSE(a.valid());
    UniqueFd c;
    c = std::move(b);
    EXPECT_EQ(c.get(), 1234);
    EXPECT_EQ(closer.closes, 0);
    c.reset(4321);
    EXPECT_EQ(closer.closes, 1);
    EXPECT_EQ(closer.last, 1234);
  }
  EXPECT_EQ(closer.closes, 2);
  EXPECT_EQ(closer.last, 4321);
}

TEST(UniqueFd, ClosesARealDescriptor) {
  int p[2];
  ASSERT_EQ(::pipe(p), 0);
  { UniqueFd r(p[0]); }
  ::close(p[1]);
  EXPECT_EQ(::fcntl(p[0], F_GETFD), -1);  // closed
}

}  // namespace
}  // namespace sqpose::hal
