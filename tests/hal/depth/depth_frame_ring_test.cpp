// SPDX-License-Identifier: BSD-3-Clause
// The fixed ring behind every depth source.
#include "sqpose/hal/depth_frame_ring.hpp"

#include <thread>

#include <gtest/gtest.h>

namespace sqpose::hal {
namespace {

DepthFrame meta(std::uint64_t seq) {
  DepthFrame m;
  m.sequence = seq;
  return m;
}

TEST(DepthFrameRing, DeliversInOrderAndRecyclesSlots) {
  DepthFrameRing ring(4, 2);
  for (std::uint64_t s = 0; s < 10; ++s) {
    const int slot = ring.acquire();
    ASSERT_GE(slot, 0);
    ring.pixels(slot)[0] = static_cast<std::uint16_t>(s);
    ring.publish(slot, meta(s));
    auto f = ring.try_take();
    ASSERT_TRUE(f.has_value());
    EXPECT_EQ(f->sequence, s);
    EXPECT_EQ(f->raw[0], s);
    EXPECT_EQ(f->width, 4u);
    ring.release(f->slot);
  }
  EXPECT_EQ(ring.overwritten(), 0u);
}

TEST(DepthFrameRing, SlowConsumerLosesTheOldestNotTheNewest) {
  DepthFrameRing ring(2, 2);
  for (std::uint64_t s = 0; s < 5; ++s) {
    const int slot = ring.acquire();
    ASSERT_GE(slot, 0);
    ring.publish(slot, meta(s));
  }
  EXPECT_EQ(ring.overwritten(), 5u - DepthFrameRing::kSlots);
  auto f = ring.try_take();
  ASSERT_TRUE(f.has_value());
  EXPECT_EQ(f->sequence, 5u - DepthFrameRing::kSlots);
}

TEST(DepthFrameRing, HeldSlotsAreNeverOverwritten) {
  DepthFrameRing ring(2, 2);
  std::vector<DepthFrame> held;
  for (std::size_t i = 0; i < DepthFrameRing::kSlots; ++i) {
    const int slot = ring.acquire();
    ASSERT_GE(slot, 0);
    ring.publish(slot, meta(i));
    held.push_back(ring.try_take().value());
  }
  EXPECT_EQ(ring.acquire(), -1);  // the producer must drop its frame, not ours
  ring.release(held[1].slot);
  ring.release(held[1].slot);  // twice: harmless
  EXPECT_EQ(ring.acquire(), held[1].slot);
}

TEST(DepthFrameRing, ErrorWakesAWaiterButReadyFramesGoFirst) {
  DepthFrameRing ring(2, 2);
  EXPECT_EQ(ring.wait(0).error().code, Errc::timeout);
  const int slot = ring.acquire();
  ring.publish(slot, meta(1));
  ring.set_error(Errc::no_device);
  auto f = ring.wait(1000);
  ASSERT_TRUE(f.has_value());
  ring.release(f->slot);
  EXPECT_EQ(ring.wait(1000).error().code, Errc::no_device);
  ring.clear_error();
  EXPECT_EQ(ring.wait(0).error().code, Errc::timeout);
}

TEST(DepthFrameRing, WaitReturnsAFramePublishedByAnotherThread) {
  DepthFrameRing ring(2, 2);
  std::thread producer([&] {
    const int slot = ring.acquire();
    ring.publish(slot, meta(42));
  });
  auto f = ring.wait(10'000);
  producer.join();
  ASSERT_TRUE(f.has_value());
  EXPECT_EQ(f->sequence, 42u);
}

}  // namespace
}  // namespace sqpose::hal
