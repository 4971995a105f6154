// SPDX-License-Identifier: BSD-3-Clause
// The DepthSource contract as a typed, parameterised gtest suite. Each test binary that can
// run an implementation instantiates it with a harness:
//   struct Harness { bool SetUp(); DepthSource& source(); };  (SetUp false = skip)
// FakenectReplaySource runs it in sqpose_hal_depth_tests; KinectDepthSource (libusb, on the
// umockdev fake camera) in sqpose_hal_kinect_umockdev_tests; replay::DepthFileReplaySource
// (preload and per-frame) in sqpose_replay_tests.
#pragma once

#include <cmath>
#include <vector>

#include <gtest/gtest.h>

#include "sqpose/hal/capacity.hpp"
#include "sqpose/hal/depth_source.hpp"

namespace sqpose::hal::test {

template <typename H>
class DepthSourceContract : public ::testing::Test {
 protected:
  void SetUp() override {
    if (!h.SetUp()) GTEST_SKIP() << "this implementation cannot run here";
    ASSERT_TRUE(src().start().ok());
  }
  DepthSource& src() { return h.source(); }
  Result<DepthFrame> next() {
    for (int i = 0; i < 50; ++i) {
      auto f = src().next_frame(2000);
      if (f || (f.error().code != Errc::timeout && f.error().code != Errc::invalid_argument)) return f;
    }
    return src().next_frame(0);
  }
  H h;
};
TYPED_TEST_SUITE_P(DepthSourceContract);

TYPED_TEST_P(DepthSourceContract, FramesAreFullSizeAndInOrder) {
  std::uint64_t last_seq = 0;
  std::uint64_t last_ticks = 0;
  for (int i = 0; i < 3; ++i) {
    auto f = this->next();
    ASSERT_TRUE(f.has_value()) << to_string(f.error().code);
    EXPECT_EQ(f->width, capacity::kDepthWidth);
    EXPECT_EQ(f->height, capacity::kDepthHeight);
    ASSERT_EQ(f->raw.size(), capacity::kDepthPixels);
    if (i > 0) {
      EXPECT_GT(f->sequence, last_seq);
      EXPECT_GT(f->device_ticks, last_ticks);
    }
    last_seq = f->sequence;
    last_ticks = f->device_ticks;
    for (std::size_t p = 0; p < f->raw.size(); p += 101) ASSERT_LE(f->raw[p], kRawDepthInvalid);
    this->src().release(*f);
  }
  EXPECT_GE(this->src().stats().frames, 3u);
  EXPECT_EQ(this->src().state(), SourceState::streaming);
}

TYPED_TEST_P(DepthSourceContract, AHeldFrameIsNeverOverwritten) {
  auto held = this->next();
  ASSERT_TRUE(held.has_value());
  const std::vector<std::uint16_t> copy(held->raw.begin(), held->raw.end());
  for (int i = 0; i < 4; ++i) {
    auto f = this->next();
    ASSERT_TRUE(f.has_value());
    EXPECT_NE(f->slot, held->slot);
    this->src().release(*f);
  }
  EXPECT_TRUE(std::equal(copy.begin(), copy.end(), held->raw.begin()));
  this->src().release(*held);
}

TYPED_TEST_P(DepthSourceContract, WithEverySlotHeldNothingIsOverwritten) {
  std::vector<DepthFrame> held;
  std::vector<std::uint16_t> first;
  for (std::size_t i = 0; i < capacity::kDepthRingSlots; ++i) {
    auto f = this->next();
    ASSERT_TRUE(f.has_value());
    if (i == 0) first.assign(f->raw.begin(), f->raw.end());
    held.push_back(*f);
  }
  auto none = this->src().next_frame(50);
  EXPECT_FALSE(none.has_value());
  EXPECT_TRUE(std::equal(first.begin(), first.end(), held[0].raw.begin()));
  this->src().release(held[1]);
  auto again = this->next();
  ASSERT_TRUE(again.has_value());
  EXPECT_EQ(again->slot, held[1].slot);
  this->src().release(*again);
  this->src().release(held[0]);
  this->src().release(held[2]);
}

TYPED_TEST_P(DepthSourceContract, StopThenStartAgain) {
  auto f = this->next();
  ASSERT_TRUE(f.has_value());
  this->src().release(*f);
  this->src().stop();
  EXPECT_EQ(this->src().state(), SourceState::stopped);
  EXPECT_EQ(this->src().next_frame(0).error().code, Errc::unavailable);
  this->src().stop();  // twice is harmless
  ASSERT_TRUE(this->src().start().ok());
  auto g = this->next();
  ASSERT_TRUE(g.has_value());
  this->src().release(*g);
}

TYPED_TEST_P(DepthSourceContract, CalibrationTurnsRawIntoMetres) {
  const DepthCalibration& c = this->src().calibration();
  EXPECT_TRUE(std::isnan(c.to_metres(kRawDepthInvalid)));
  const float z = c.to_metres(800);
  EXPECT_GT(z, 0.8f);
  EXPECT_LT(z, 1.6f);
  EXPECT_GT(c.intrinsics.fx, 400.0f);
  EXPECT_GT(c.intrinsics.cx, 200.0f);
}

REGISTER_TYPED_TEST_SUITE_P(DepthSourceContract, FramesAreFullSizeAndInOrder,
                            AHeldFrameIsNeverOverwritten, WithEverySlotHeldNothingIsOverwritten,
                            StopThenStartAgain, CalibrationTurnsRawIntoMetres);

}  // namespace sqpose::hal::test
