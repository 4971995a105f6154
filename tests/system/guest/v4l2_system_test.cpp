// SPDX-License-Identifier: BSD-3-Clause
// V4l2Camera against a real V4L2 driver: vivid (the kernel's virtual video test driver,
// loaded by the guest's init with one capture node, its webcam input). Format
// negotiation as the driver decides it (sizes snapped to the webcam's discrete list,
// YUYV and GREY), mmap streaming with the driver's sequence numbers and timestamps, and
// an unplug while streaming: the platform device is unbound from vivid, the node goes
// away under the open descriptor (the driver's ioctls fail, poll reports an error), the
// camera reports Errc::no_device and keeps a held frame mapped; after a rebind the node
// returns and the camera reopens it by itself.
#include <sys/stat.h>
#include <time.h>

#include <chrono>
#include <cstdio>
#include <set>
#include <thread>

#include <gtest/gtest.h>

#include "sqpose/hal/v4l2_camera.hpp"

namespace sqpose::hal {
namespace {

constexpr const char* kNode = "/dev/video0";

bool write_sysfs(const char* path, const char* value) {
  std::FILE* f = std::fopen(path, "w");
  if (!f) return false;
  const bool ok = std::fputs(value, f) >= 0;
  return std::fclose(f) == 0 && ok;
}

bool exists(const char* p) {
  struct stat st{};
  return ::stat(p, &st) == 0;
}

MonoNs mono_now() {
  timespec ts{};
  clock_gettime(CLOCK_MONOTONIC, &ts);
  return MonoNs{ts.tv_sec} * 1'000'000'000 + ts.tv_nsec;
}

V4l2Camera::Options options(std::uint32_t w, std::uint32_t h, PixelFormat pf = PixelFormat::yuyv) {
  V4l2Camera::Options o;
  o.path = kNode;
  o.requested.width = w;
  o.requested.height = h;
  o.requested.pixel_format = pf;
  o.reopen_backoff_min_ns = 50 * kNsPerMs;
  o.reopen_backoff_max_ns = 400 * kNsPerMs;
  return o;
}

class Vivid : public ::testing::Test {
 protected:
  void SetUp() override { ASSERT_TRUE(exists(kNode)) << "no /dev/video0: the guest's init loads vivid"; }
};

TEST_F(Vivid, NegotiatesWhatTheDriverOffers) {
  {
    V4l2Camera cam(options(320, 180));
    ASSERT_TRUE(cam.start().ok());
    const ImageFormat f = cam.format();
    EXPECT_EQ(f.width, 320u);
    EXPECT_EQ(f.height, 180u);
    EXPECT_EQ(f.pixel_format, PixelFormat::yuyv);
    EXPECT_GE(f.bytes_per_line, 640u);
    EXPECT_EQ(f.size_image, f.bytes_per_line * f.height);
    EXPECT_GE(cam.buffer_count(), 2u);
  }
  {
    // Not a webcam size: vivid snaps it to one of its discrete sizes and the camera
    // reports what the driver chose, not what was asked.
    V4l2Camera cam(options(333, 222));
    ASSERT_TRUE(cam.start().ok());
    const ImageFormat f = cam.format();
    const std::set<std::pair<std::uint32_t, std::uint32_t>> webcam{
        {320, 180}, {640, 360}, {640, 480}, {1280, 720}, {1920, 1080}, {3840, 2160}};
    EXPECT_TRUE(webcam.count({f.width, f.height})) << f.width << "x" << f.height;
    EXPECT_FALSE(f.width == 333 && f.height == 222);
    EXPECT_EQ(f.size_image, f.bytes_per_line * f.height);
    auto fr = cam.next_frame(5000);
    ASSERT_TRUE(fr) << fr.error().detail;
    EXPECT_EQ(fr->data.size(), f.size_image);
    EXPECT_TRUE(cam.release(*fr).ok());
  }
  {
    V4l2Camera cam(options(320, 180, PixelFormat::grey));
    ASSERT_TRUE(cam.start().ok());
    EXPECT_EQ(cam.format().pixel_format, PixelFormat::grey);
    EXPECT_GE(cam.format().bytes_per_line, 320u);
    auto fr = cam.next_frame(5000);
    ASSERT_TRUE(fr) << fr.error().detail;
    EXPECT_EQ(fr->format.pixel_format, PixelFormat::grey);
    EXPECT_TRUE(cam.release(*fr).ok());
  }
}

TEST_F(Vivid, StreamsWithDriverSequenceAndMonotonicStamps) {
  V4l2Camera cam(options(320, 180));
  ASSERT_TRUE(cam.start().ok());
  const MonoNs t0 = mono_now();
  std::uint64_t last_seq = 0;
  MonoNs last_ts = 0;
  std::uint64_t dropped = 0;
  constexpr int kFrames = 8;
  for (int i = 0; i < kFrames; ++i) {
    auto f = cam.next_frame(5000);
    ASSERT_TRUE(f) << "frame " << i << ": " << f.error().detail;
    EXPECT_EQ(f->data.size(), cam.format().size_image);
    if (i == 0) {
      EXPECT_EQ(f->sequence, 0u);  // normalised to the first frame
    } else {
      EXPECT_GT(f->sequence, last_seq);
      EXPECT_EQ(f->sequence - last_seq - 1, f->dropped_before);  // gaps are dropped frames
      EXPECT_GT(f->timestamp_ns, last_ts);
    }
    dropped += f->dropped_before;
    // CLOCK_MONOTONIC, from the driver (vivid derives its stamps from the sequence and the
    // frame period, so under emulation they can run a little ahead of the clock).
    EXPECT_GE(f->timestamp_ns, t0 - 2'000'000'000);
    EXPECT_LE(f->timestamp_ns, mono_now() + 2'000'000'000);
    last_seq = f->sequence;
    last_ts = f->timestamp_ns;
    // The test pattern is not all zero bytes.
    bool nonzero = false;
    for (std::byte b : f->data) nonzero |= b != std::byte{0};
    EXPECT_TRUE(nonzero);
    ASSERT_TRUE(cam.release(*f).ok());
  }
  const CameraStats s = cam.stats();
  EXPECT_EQ(s.frames, static_cast<std::uint64_t>(kFrames));
  EXPECT_EQ(s.dropped, dropped);
  EXPECT_EQ(last_seq, kFrames - 1 + dropped);
  EXPECT_EQ(s.errored, 0u);
  EXPECT_EQ(s.disconnects, 0u);
  cam.stop();
  EXPECT_EQ(cam.state(), SourceState::stopped);
}

TEST_F(Vivid, UnbindWhileStreamingIsAnUnplugThenReopens) {
  V4l2Camera cam(options(320, 180));
  ASSERT_TRUE(cam.start().ok());
  auto held = cam.next_frame(5000);
  ASSERT_TRUE(held) << held.error().detail;
  auto f = cam.next_frame(5000);
  ASSERT_TRUE(f);
  ASSERT_TRUE(cam.release(*f).ok());

  ASSERT_TRUE(write_sysfs("/sys/bus/platform/drivers/vivid/unbind", "vivid.0"));
  Errc seen = Errc::ok;
  for (int i = 0; i < 50 && seen != Errc::no_device; ++i) {
    auto r = cam.next_frame(200);
    if (r) {
      ASSERT_TRUE(cam.release(*r).ok());  // frames completed before the unbind
    } else {
      seen = r.error().code;
    }
  }
  EXPECT_EQ(seen, Errc::no_device);
  EXPECT_EQ(cam.state(), SourceState::disconnected);
  EXPECT_EQ(cam.stats().disconnects, 1u);
  // The node is gone; the held frame's mapping is still there and readable.
  EXPECT_FALSE(exists(kNode));
  std::uint32_t sum = 0;
  for (std::byte b : held->data) sum += static_cast<std::uint32_t>(b);
  EXPECT_GT(sum, 0u);
  // While the device is away, next_frame keeps reporting the unplug (reopen fails).
  for (int i = 0; i < 3; ++i) {
    auto r = cam.next_frame(100);
    ASSERT_FALSE(r);
    EXPECT_EQ(r.error().code, Errc::no_device);
    std::this_thread::sleep_for(std::chrono::milliseconds(60));
  }
  EXPECT_TRUE(cam.release(*held).ok());  // unmaps: the old node can go for good

  ASSERT_TRUE(write_sysfs("/sys/bus/platform/drivers/vivid/bind", "vivid.0"));
  for (int i = 0; i < 50 && !exists(kNode); ++i) std::this_thread::sleep_for(std::chrono::milliseconds(100));
  ASSERT_TRUE(exists(kNode)) << "vivid did not come back as /dev/video0";
  // next_frame() answers no_device at once until the back-off (at most 400 ms here) has
  // passed, then reopens; give it up to 20 s of guest time.
  bool streaming = false;
  for (int i = 0; i < 200 && !streaming; ++i) {
    auto r = cam.next_frame(300);
    if (r) {
      streaming = true;
      EXPECT_TRUE(cam.release(*r).ok());
    } else {
      std::this_thread::sleep_for(std::chrono::milliseconds(100));
    }
  }
  EXPECT_TRUE(streaming) << "no frame after the node returned";
  EXPECT_EQ(cam.stats().reopens, 1u);
  EXPECT_EQ(cam.state(), SourceState::streaming);
}

}  // namespace
}  // namespace sqpose::hal
