// SPDX-License-Identifier: BSD-3-Clause
#include "sqpose/core/fixed_vector.hpp"
#include "sqpose/core/status.hpp"

#include <gtest/gtest.h>

#include <string>
#include <vector>

namespace sqpose {
namespace {

Result<int> half(int v) {
  if (v % 2) return unexpected(Errc::invalid_argument, "odd");
  return v / 2;
}

Status chain(int v, int& out) {
  auto r = half(v);
  if (!r) return r.error();
  out = *r;
  SQPOSE_TRY(Status());
  return {};
}

TEST(Status, DefaultIsOkAndCodesHaveNames) {
  EXPECT_TRUE(Status().ok());
  const Status s(Errc::timeout, "no frame");
  EXPECT_FALSE(s.ok());
  EXPECT_EQ(s.code(), Errc::timeout);
  EXPECT_STREQ(s.detail(), "no frame");
  EXPECT_STREQ(to_string(Errc::capacity_exceeded), "capacity exceeded");
}

TEST(Result, HoldsValueOrError) {
  auto a = half(8);
  ASSERT_TRUE(a.has_value());
  EXPECT_EQ(*a, 4);
  auto b = half(7);
  ASSERT_FALSE(b);
  EXPECT_EQ(b.error().code, Errc::invalid_argument);
  int out = 0;
  EXPECT_TRUE(chain(6, out).ok());
  EXPECT_EQ(out, 3);
  EXPECT_EQ(chain(5, out).code(), Errc::invalid_argument);
}

TEST(Result, AccessingTheValueOfAnErrorPanics) {
  auto b = half(7);
  EXPECT_DEATH((void)b.value(), "");
}

TEST(ErrorContext, HoldsTextUpToItsCapacityAndMarksACut) {
  ErrorContext c("sqposed.conf:");
  c.append_int(12).append(": key ").append_int(-7);
  EXPECT_EQ(c.view(), "sqposed.conf:12: key -7");
  EXPECT_FALSE(c.truncated());
  ErrorContext full;
  const std::string longer(capacity::kErrorContextChars + 40, 'x');
  full.append(longer).append("more");
  EXPECT_TRUE(full.truncated());
  ASSERT_EQ(full.size(), capacity::kErrorContextChars);
  EXPECT_EQ(full.view().substr(full.size() - 3), "...");
  EXPECT_EQ(full.view().substr(0, 10), std::string(10, 'x'));
  EXPECT_EQ(std::string(full.c_str()).size(), full.size());  // terminated
}

TEST(ErrorContext, MessageJoinsContextAndDetail) {
  const Error e{Errc::io, 5, "cannot read", {}};
  EXPECT_EQ(message(e).view(), "cannot read");
  EXPECT_EQ(message(e.with_context("/tmp/a.pcd")).view(), "/tmp/a.pcd: cannot read");
  EXPECT_EQ(message(Error{Errc::timeout, 0, "", {}}).view(), "timeout");
  auto r = [] () -> Result<int> { return unexpected(Errc::invalid_argument, "f.ply:3: bad count", ""); }();
  ASSERT_FALSE(r);
  EXPECT_EQ(message(r.error()).view(), "f.ply:3: bad count");
  const Status s = r.error().with_context("g");
  EXPECT_EQ(s.message().view(), "g");
  EXPECT_EQ(s.code(), Errc::invalid_argument);
}

TEST(FixedVector, BehavesLikeStdVectorUntilFull) {
  FixedVector<int, 5> v;
  std::vector<int> ref;
  for (int i = 0; i < 5; ++i) {
    ASSERT_TRUE(v.try_push_back(i * i));
    ref.push_back(i * i);
  }
  EXPECT_TRUE(v.full());
  EXPECT_FALSE(v.try_push_back(99));
  ASSERT_EQ(v.size(), ref.size());
  for (std::size_t i = 0; i < ref.size(); ++i) EXPECT_EQ(v[i], ref[i]);
  EXPECT_TRUE(v.resize(2));
  EXPECT_EQ(v.size(), 2u);
  EXPECT_FALSE(v.resize(6));
  FixedVectorBase<int>& base = v;
  EXPECT_EQ(base.capacity(), 5u);
  v.clear();
  EXPECT_TRUE(v.empty());
}

}  // namespace
}  // namespace sqpose
