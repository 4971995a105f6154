// SPDX-License-Identifier: BSD-3-Clause
// The CameraSource contract, one typed suite run against every implementation that runs
// without a video device: V4l2Camera over the scripted fake driver (the syscall seam), and the
// image-sequence mock.
#include <cstring>
#include <memory>

#include <gtest/gtest.h>

#include "fake_v4l2_driver.hpp"
#include "sqpose/hal/image_sequence_camera.hpp"
#include "sqpose/hal/v4l2_camera.hpp"

namespace sqpose::hal {
namespace {

using test::FakeV4l2Driver;

bool bytes_match(const CameraFrame& f, std::uint32_t sequence) {
  for (std::size_t i = 0; i < f.data.size(); i += 997) {
    if (static_cast<std::uint8_t>(f.data[i]) != FakeV4l2Driver::pixel(sequence, i)) return false;
  }
  return !f.data.empty();
}

class V4l2Harness {
 public:
  V4l2Harness() {
    V4l2Camera::Options o;
    o.path = driver.node;
    cam_ = std::make_unique<V4l2Camera>(o, driver, clock);
  }
  CameraSource& cam() { return *cam_; }
  void push(int n) {
    for (int i = 0; i < n; ++i) driver.frames.push_back({seq_++});
  }
  void drop(std::uint32_t n) { seq_ += n; }
  void unplug() { driver.unplug(); }
  void replug() {
    driver.replug();
    clock.advance_ms(10'000);
  }

  FakeV4l2Driver driver;
  ManualClock clock;

 private:
  std::unique_ptr<V4l2Camera> cam_;
  std::uint32_t seq_ = 0;
};

class MockHarness {
 public:
  MockHarness() : cam_(ImageFormat{}, clock, 33'333'333) {}
  CameraSource& cam() { return cam_; }
  void push(int n, bool lost = false) {
    const std::size_t size = cam_.format().size_image;
    for (int i = 0; i < n; ++i) {
      std::vector<std::byte> img(size);
      for (std::size_t j = 0; j < size; ++j) img[j] = std::byte{FakeV4l2Driver::pixel(seq_, j)};
      ++seq_;
      ASSERT_TRUE(cam_.add_image(img, lost).ok());
    }
  }
  void drop(std::uint32_t n) { push(static_cast<int>(n), true); }
  void unplug() { cam_.unplug(); }
  void replug() { cam_.replug(); }
  ManualClock clock;

 private:
  ImageSequenceCamera cam_;
  std::uint32_t seq_ = 0;
};

template <typename H>
class CameraContract : public ::testing::Test {
 protected:
  void SetUp() override { ASSERT_TRUE(h.cam().start().ok()); }
  H h;
};
using Implementations = ::testing::Types<V4l2Harness, MockHarness>;
class Names {
 public:
  template <typename T>
  static std::string GetName(int) {
    return std::is_same_v<T, V4l2Harness> ? "V4l2OverFakeDriver" : "ImageSequence";
  }
};
TYPED_TEST_SUITE(CameraContract, Implementations, Names);

TYPED_TEST(CameraContract, StartsStreamingWithTheDefaultFormat) {
  EXPECT_EQ(this->h.cam().state(), SourceState::streaming);
  const ImageFormat f = this->h.cam().format();
  EXPECT_EQ(f.width, 640u);
  EXPECT_EQ(f.height, 480u);
  EXPECT_EQ(f.pixel_format, PixelFormat::yuyv);
  EXPECT_GE(f.bytes_per_line, 640u * 2);
  EXPECT_GE(f.size_image, f.bytes_per_line * 480);
}

TYPED_TEST(CameraContract, DeliversFramesInOrderWithTheirBytes) {
  this->h.push(3);
  for (std::uint32_t s = 0; s < 3; ++s) {
    auto f = this->h.cam().next_frame(100);
    ASSERT_TRUE(f.has_value()) << to_string(f.error().code);
    EXPECT_EQ(f->sequence, s);
    EXPECT_EQ(f->dropped_before, 0u);
    EXPECT_EQ(f->data.size(), this->h.cam().format().size_image);
    EXPECT_TRUE(bytes_match(*f, s));
    EXPECT_TRUE(this->h.cam().release(*f).ok());
  }
  EXPECT_EQ(this->h.cam().stats().frames, 3u);
}

TYPED_TEST(CameraContract, NothingArrivingIsATimeout) {
  EXPECT_EQ(this->h.cam().next_frame(10).error().code, Errc::timeout);
  EXPECT_GE(this->h.cam().stats().timeouts, 1u);
}

TYPED_TEST(CameraContract, SequenceGapsAreDroppedFrames) {
  this->h.push(1);
  this->h.drop(2);
  this->h.push(1);
  auto a = this->h.cam().next_frame(100);
  ASSERT_TRUE(a.has_value());
  ASSERT_TRUE(this->h.cam().release(*a).ok());
  auto b = this->h.cam().next_frame(100);
  ASSERT_TRUE(b.has_value());
  EXPECT_EQ(b->sequence, 3u);
  EXPECT_EQ(b->dropped_before, 2u);
  EXPECT_TRUE(bytes_match(*b, 3));
  EXPECT_EQ(this->h.cam().stats().dropped, 2u);
}

TYPED_TEST(CameraContract, HeldBuffersAreNeverReused) {
  this->h.push(static_cast<int>(capacity::kCameraBuffers) + 1);
  std::vector<CameraFrame> held;
  for (std::uint32_t i = 0; i < capacity::kCameraBuffers; ++i) {
    auto f = this->h.cam().next_frame(100);
    ASSERT_TRUE(f.has_value());
    for (const CameraFrame& g : held) EXPECT_NE(g.slot, f->slot);
    held.push_back(*f);
  }
  EXPECT_EQ(this->h.cam().next_frame(100).error().code, Errc::busy);
  for (std::uint32_t i = 0; i < held.size(); ++i) EXPECT_TRUE(bytes_match(held[i], i));
  ASSERT_TRUE(this->h.cam().release(held[0]).ok());
  auto f = this->h.cam().next_frame(100);
  ASSERT_TRUE(f.has_value());
  EXPECT_EQ(f->sequence, capacity::kCameraBuffers);
}

TYPED_TEST(CameraContract, ReleasingTwiceIsRefused) {
  this->h.push(1);
  auto f = this->h.cam().next_frame(100);
  ASSERT_TRUE(f.has_value());
  EXPECT_TRUE(this->h.cam().release(*f).ok());
  EXPECT_EQ(this->h.cam().release(*f).code(), Errc::invalid_argument);
}

TYPED_TEST(CameraContract, UnplugIsNoDeviceThenStreamingResumes) {
  this->h.push(1);
  auto f = this->h.cam().next_frame(100);
  ASSERT_TRUE(f.has_value());
  ASSERT_TRUE(this->h.cam().release(*f).ok());
  this->h.unplug();
  EXPECT_EQ(this->h.cam().next_frame(100).error().code, Errc::no_device);
  EXPECT_EQ(this->h.cam().state(), SourceState::disconnected);
  EXPECT_EQ(this->h.cam().next_frame(100).error().code, Errc::no_device);
  this->h.replug();
  this->h.push(1);
  auto g = this->h.cam().next_frame(100);
  ASSERT_TRUE(g.has_value()) << to_string(g.error().code);
  EXPECT_EQ(this->h.cam().state(), SourceState::streaming);
  EXPECT_EQ(this->h.cam().stats().disconnects, 1u);
  EXPECT_EQ(this->h.cam().stats().reopens, 1u);
}

TYPED_TEST(CameraContract, StoppedIsUnavailable) {
  this->h.cam().stop();
  EXPECT_EQ(this->h.cam().next_frame(0).error().code, Errc::unavailable);
  EXPECT_EQ(this->h.cam().state(), SourceState::stopped);
}

}  // namespace
}  // namespace sqpose::hal
