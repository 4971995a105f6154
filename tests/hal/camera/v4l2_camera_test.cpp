// SPDX-License-Identifier: BSD-3-Clause
// V4l2Camera specifics against the scripted driver: what it refuses at open, what it
// reads back from the driver, errored and short buffers, timestamps, unplug with a frame
// still held, a release that meets the unplug, frames held across several stops, back-off,
// and that stop() gives every resource back.
#include "sqpose/hal/v4l2_camera.hpp"

#include <gtest/gtest.h>

#include <vector>

#include "fake_v4l2_driver.hpp"

namespace sqpose::hal {
namespace {

using test::FakeV4l2Driver;

class V4l2 : public ::testing::Test {
 protected:
  std::unique_ptr<V4l2Camera> make(ImageFormat requested = {}) {
    V4l2Camera::Options o;
    o.path = driver.node;
    o.requested = requested;
    return std::make_unique<V4l2Camera>(o, driver, clock);
  }
  FakeV4l2Driver driver;
  ManualClock clock{5'000'000'000};
};

TEST_F(V4l2, MissingNodeIsNotFound) {
  driver.present = false;
  auto cam = make();
  const Status s = cam->start();
  EXPECT_EQ(s.code(), Errc::not_found);
  EXPECT_EQ(s.error().sys_errno, ENOENT);
  EXPECT_EQ(cam->state(), SourceState::stopped);
  EXPECT_EQ(s.context().view(), driver.node);  // the error names the node
  EXPECT_EQ(s.message().view(), driver.node + ": no such video device node");
}

TEST_F(V4l2, NodeThatCannotCaptureIsRefused) {
  driver.capture_capable = false;  // e.g. the UVC metadata node
  auto cam = make();
  EXPECT_EQ(cam->start().code(), Errc::unavailable);
  EXPECT_EQ(driver.closes, driver.opens);
}

TEST_F(V4l2, GreyIsNegotiatedAndReadBack) {
  ImageFormat want;
  want.pixel_format = PixelFormat::grey;
  auto cam = make(want);
  ASSERT_TRUE(cam->start().ok());
  EXPECT_EQ(cam->format().pixel_format, PixelFormat::grey);
  EXPECT_EQ(cam->format().bytes_per_line, 640u);
  EXPECT_EQ(cam->format().size_image, 640u * 480u);
}

TEST_F(V4l2, FormatTheCameraDoesNotOfferIsRefused) {
  driver.offer_grey = false;  // the driver answers with YUYV instead
  ImageFormat want;
  want.pixel_format = PixelFormat::grey;
  auto cam = make(want);
  EXPECT_EQ(cam->start().code(), Errc::unavailable);
  EXPECT_EQ(driver.mmaps, driver.munmaps);
}

TEST_F(V4l2, DriverAdjustmentsAreWhatCounts) {
  driver.extra_stride = 64;
  ImageFormat want;
  want.width = 1280;
  want.height = 720;
  auto cam = make(want);
  ASSERT_TRUE(cam->start().ok());
  EXPECT_EQ(cam->format().width, 640u);
  EXPECT_EQ(cam->format().height, 480u);
  EXPECT_EQ(cam->format().bytes_per_line, 640u * 2 + 64);
  EXPECT_EQ(cam->format().size_image, (640u * 2 + 64) * 480);
}

TEST_F(V4l2, FourBuffersAreMappedAndQueuedAndFewerThanTwoRefused) {
  auto cam = make();
  ASSERT_TRUE(cam->start().ok());
  EXPECT_EQ(cam->buffer_count(), 4u);
  EXPECT_EQ(driver.mmaps, 4);
  EXPECT_EQ(driver.queued.size(), 4u);
  EXPECT_TRUE(driver.streaming);
  cam->stop();

  driver.buffers_granted = 1;
  auto one = make();
  EXPECT_EQ(one->start().code(), Errc::unavailable);
}

TEST_F(V4l2, ErroredAndShortBuffersAreRequeuedNotReturned) {
  auto cam = make();
  ASSERT_TRUE(cam->start().ok());
  const int qbufs = driver.qbufs;
  driver.frames.push_back({0, 0, true});      // errored
  driver.frames.push_back({1, 1000, false});  // short: 1000 bytes of an image
  driver.frames.push_back({2});
  auto f = cam->next_frame(100);
  ASSERT_TRUE(f.has_value());
  EXPECT_EQ(f->sequence, 2u);
  EXPECT_EQ(f->dropped_before, 2u);  // the consumer lost two frames
  EXPECT_EQ(cam->stats().errored, 1u);
  EXPECT_EQ(cam->stats().short_buffers, 1u);
  EXPECT_EQ(cam->stats().dropped, 0u);  // the driver itself skipped nothing
  EXPECT_EQ(driver.qbufs, qbufs + 2);   // both went straight back to the driver
  EXPECT_EQ(driver.queued.size(), 3u);  // three queued, one held
}

TEST_F(V4l2, SequenceStartsAtZeroWhateverTheDriverSays) {
  auto cam = make();
  ASSERT_TRUE(cam->start().ok());
  driver.frames.push_back({1000});
  driver.frames.push_back({1001});
  auto a = cam->next_frame(100);
  ASSERT_TRUE(a.has_value());
  EXPECT_EQ(a->sequence, 0u);
  ASSERT_TRUE(cam->release(*a).ok());
  auto b = cam->next_frame(100);
  ASSERT_TRUE(b.has_value());
  EXPECT_EQ(b->sequence, 1u);
}

TEST_F(V4l2, MonotonicStampsAreKeptOthersReplacedByOurClock) {
  auto cam = make();
  ASSERT_TRUE(cam->start().ok());
  driver.frames.push_back({0, 0, false, true, 1'234'567});
  driver.frames.push_back({1, 0, false, false, 99});
  auto a = cam->next_frame(100);
  ASSERT_TRUE(a.has_value());
  EXPECT_EQ(a->timestamp_ns, 1'234'567'000);
  ASSERT_TRUE(cam->release(*a).ok());
  auto b = cam->next_frame(100);
  ASSERT_TRUE(b.has_value());
  EXPECT_EQ(b->timestamp_ns, clock.now_ns());
}

TEST_F(V4l2, HeldFrameSurvivesAnUnplugUntilReleased) {
  auto cam = make();
  ASSERT_TRUE(cam->start().ok());
  driver.frames.push_back({7});
  auto f = cam->next_frame(100);
  ASSERT_TRUE(f.has_value());
  driver.unplug();
  const auto lost = cam->next_frame(100);
  EXPECT_EQ(lost.error().code, Errc::no_device);
  EXPECT_EQ(lost.error().context.view(), driver.node);
  EXPECT_EQ(driver.munmaps, driver.mmaps - 1);  // the held buffer stays mapped
  EXPECT_EQ(static_cast<std::uint8_t>(f->data[100]), FakeV4l2Driver::pixel(7, 100));
  EXPECT_TRUE(cam->release(*f).ok());
  EXPECT_EQ(driver.munmaps, driver.mmaps);
  EXPECT_EQ(driver.closes, driver.opens);
}

// A release whose QBUF meets the unplug still gives the buffer back: it is unmapped with
// the stream, not kept as if the consumer held it (the fuzz regression
// release-fails-on-unplug-leaks-mapping: such buffers piled up until the orphan table
// overflowed and their mappings were lost for good).
TEST_F(V4l2, ReleaseThatMeetsAnUnplugStillGivesTheBufferBack) {
  auto cam = make();
  ASSERT_TRUE(cam->start().ok());
  driver.frames.push_back({0});
  auto f = cam->next_frame(100);
  ASSERT_TRUE(f.has_value());
  driver.unplug();
  EXPECT_EQ(cam->release(*f).code(), Errc::no_device);
  EXPECT_EQ(cam->state(), SourceState::disconnected);
  EXPECT_EQ(driver.munmaps, driver.mmaps);
  EXPECT_EQ(driver.closes, driver.opens);
}

// Frames held across stops stay mapped until released, however many streams they come
// from: a stream starts only while a teardown could keep all of its buffers.
TEST_F(V4l2, FramesHeldAcrossStopsKeepTheirMappingsUntilReleased) {
  auto cam = make();
  std::vector<CameraFrame> held;
  auto hold = [&](std::uint32_t n) {
    for (std::uint32_t i = 0; i < n; ++i) {
      driver.frames.push_back({i});
      auto f = cam->next_frame(100);
      ASSERT_TRUE(f.has_value());
      held.push_back(*f);
    }
  };
  ASSERT_TRUE(cam->start().ok());
  hold(4);
  EXPECT_EQ(cam->next_frame(100).error().code, Errc::busy);  // every buffer held
  cam->stop();
  ASSERT_TRUE(cam->start().ok());
  hold(1);
  cam->stop();
  EXPECT_EQ(driver.munmaps, driver.mmaps - 5);  // the five held frames are still mapped
  const int opens = driver.opens;
  EXPECT_EQ(cam->start().code(), Errc::busy);   // a third stream could not keep all of its
  EXPECT_EQ(driver.opens, opens);                // buffers: refused before touching the node
  ASSERT_TRUE(cam->release(held.front()).ok());
  held.erase(held.begin());
  ASSERT_TRUE(cam->start().ok());
  hold(4);
  cam->stop();
  EXPECT_EQ(driver.munmaps, driver.mmaps - 8);
  for (const CameraFrame& f : held) EXPECT_TRUE(cam->release(f).ok());
  EXPECT_EQ(driver.munmaps, driver.mmaps);
  EXPECT_EQ(driver.closes, driver.opens);
}

TEST_F(V4l2, ReopenBacksOffWhileTheCameraIsAway) {
  auto cam = make();
  ASSERT_TRUE(cam->start().ok());
  driver.unplug();
  EXPECT_EQ(cam->next_frame(0).error().code, Errc::no_device);
  const int attempts = driver.open_attempts;
  EXPECT_EQ(cam->next_frame(0).error().code, Errc::no_device);
  EXPECT_EQ(driver.open_attempts, attempts);  // too early: no attempt
  clock.advance_ms(100);
  EXPECT_EQ(cam->next_frame(0).error().code, Errc::no_device);
  EXPECT_EQ(driver.open_attempts, attempts + 1);
  clock.advance_ms(100);  // the back-off doubled to 200 ms
  (void)cam->next_frame(0);
  EXPECT_EQ(driver.open_attempts, attempts + 1);
  clock.advance_ms(100);
  (void)cam->next_frame(0);
  EXPECT_EQ(driver.open_attempts, attempts + 2);
  driver.replug();
  clock.advance_ms(10'000);
  driver.frames.push_back({0});
  auto f = cam->next_frame(100);
  ASSERT_TRUE(f.has_value());
  EXPECT_EQ(cam->stats().reopens, 1u);
}

TEST_F(V4l2, StopGivesEverythingBack) {
  auto cam = make();
  ASSERT_TRUE(cam->start().ok());
  driver.frames.push_back({0});
  auto f = cam->next_frame(100);
  ASSERT_TRUE(f.has_value());
  ASSERT_TRUE(cam->release(*f).ok());
  cam->stop();
  EXPECT_FALSE(driver.streaming);
  EXPECT_EQ(driver.munmaps, driver.mmaps);
  EXPECT_EQ(driver.closes, driver.opens);
}

}  // namespace
}  // namespace sqpose::hal

namespace sqpose::hal {
namespace {

// The real system calls, on nodes this machine does have.
TEST(V4l2RealSyscalls, MissingNodeAndNonVideoNodeAreClearErrors) {
  V4l2Camera::Options o;
  o.path = "/dev/v4l/by-id/sqpose-no-such-camera";
  V4l2Camera missing(o);
  EXPECT_EQ(missing.start().code(), Errc::not_found);
  o.path = "/dev/null";  // opens, but QUERYCAP is not a /dev/null ioctl
  V4l2Camera null(o);
  EXPECT_EQ(null.start().code(), Errc::unavailable);
  EXPECT_EQ(null.next_frame(0).error().code, Errc::unavailable);
}

}  // namespace
}  // namespace sqpose::hal
