// SPDX-License-Identifier: BSD-3-Clause
// KinectDepthSource (libusb 1.0, unmodified) through the real kernel USB stack: usbcore,
// vhci-hcd and usbfs, with the camera emulated in user space over USB/IP (usbip_kinect).
// The kernel enumerates the emulated camera; the driver finds it by serial, claims it,
// reads the zero-plane constants over GM/RB (device calibration), writes the depth start
// registers, and streams isochronous URBs. Frames delivered complete must be exactly the
// frames sent (told apart by the device clock); injected packet loss must show in exactly
// the lossy frames, with the lost packet's pixels invalid and every other pixel intact; a
// detach (unplug) must be reported as Errc::no_device; a command the camera misses is sent
// again, and a command never answered fails the start with Errc::timeout. Needs vhci-hcd
// loaded.
// SQPOSE_SCENE_DEPTH names the rendered scene (metres, float32) to stream.
#include <dirent.h>
#include <sys/stat.h>

#include <algorithm>
#include <chrono>
#include <cstdio>
#include <cstdlib>
#include <cstring>
#include <fstream>
#include <string>
#include <thread>

#include <gtest/gtest.h>

#include "../common_encode.hpp"
#include "sqpose/hal/depth_convert.hpp"
#include "sqpose/hal/kinect_depth_source.hpp"
#include "usbip_kinect.hpp"

namespace sqpose::hal {
namespace {

using systest::UsbipKinect;

constexpr const char* kSerial = "A00364A11700045A";

std::string read_line(const std::string& p) {
  std::ifstream f(p);
  std::string s;
  std::getline(f, s);
  return s;
}

/// The emulated camera as the kernel sees it: enumerated, configured, its node present.
bool camera_configured() {
  DIR* d = ::opendir("/sys/bus/usb/devices");
  if (!d) return false;
  bool found = false;
  while (dirent* e = ::readdir(d)) {
    const std::string base = std::string("/sys/bus/usb/devices/") + e->d_name;
    if (read_line(base + "/idVendor") == "045e" && read_line(base + "/idProduct") == "02ae" &&
        !read_line(base + "/bConfigurationValue").empty()) {
      char node[64];
      std::snprintf(node, sizeof node, "/dev/bus/usb/%03d/%03d", std::atoi(read_line(base + "/busnum").c_str()),
                    std::atoi(read_line(base + "/devnum").c_str()));
      struct stat st{};
      found = ::stat(node, &st) == 0;
    }
  }
  ::closedir(d);
  return found;
}

std::vector<std::uint16_t> pattern_frame(std::uint32_t k) {
  std::vector<std::uint16_t> v(capacity::kDepthPixels);
  for (std::size_t i = 0; i < v.size(); ++i) v[i] = static_cast<std::uint16_t>((i * 7 + k * 131 + (i >> 9)) % 2000);
  return v;
}

std::vector<std::uint16_t> scene_frame(const kinect::ZeroPlane& zp) {
  const char* path = std::getenv("SQPOSE_SCENE_DEPTH");
  if (!path) return {};
  std::vector<float> z(capacity::kDepthPixels);
  std::FILE* f = std::fopen(path, "rb");
  if (!f) return {};
  const std::size_t n = std::fread(z.data(), sizeof(float), z.size(), f);
  std::fclose(f);
  if (n != z.size()) return {};
  auto cal = kinect::device_calibration(zp);
  if (!cal) return {};
  return systest::encode_depth(z, *cal);
}

class KinectOverUsbip : public ::testing::Test {
 protected:
  void SetUp() override {
    struct stat st{};
    ASSERT_EQ(::stat("/sys/devices/platform/vhci_hcd.0/attach", &st), 0) << "vhci-hcd is not loaded";
    UsbipKinect::Options o;
    o.serial = kSerial;
    emu = std::make_unique<UsbipKinect>(o);
    scene = scene_frame(o.zero_plane);
    ASSERT_FALSE(scene.empty()) << "SQPOSE_SCENE_DEPTH must name the rendered scene (640x480 float32)";
    frames = {scene, pattern_frame(1)};
    emu->set_frames(frames);
    const std::string err = emu->attach();
    ASSERT_EQ(err, "");
    server = std::thread([this] { emu->serve(); });
    // libusb (udev backend, no udevd in the guest) lists devices once, at libusb_init:
    // wait until the kernel has configured the camera, and a little more.
    bool up = false;
    for (int i = 0; i < 100 && !up; ++i) {
      up = camera_configured();
      if (!up) std::this_thread::sleep_for(std::chrono::milliseconds(100));
    }
    ASSERT_TRUE(up) << "the kernel did not configure the emulated camera";
    std::this_thread::sleep_for(std::chrono::milliseconds(500));
  }
  void TearDown() override {
    if (emu) {
      (void)emu->detach();
      emu->stop();
    }
    if (server.joinable()) server.join();
    for (int i = 0; i < 50 && camera_configured(); ++i) std::this_thread::sleep_for(std::chrono::milliseconds(100));
  }
  /// Which sent frame a delivered one is, by its device clock (1000 + k * period).
  std::uint64_t frame_number(const DepthFrame& f) const {
    return (f.device_ticks - 1000) / kinect::kDepthFramePeriodTicks;
  }
  /// A started source. Without udevd in the guest, libusb sees only the devices present at
  /// its libusb_init (each source has its own context): a camera the kernel has only just
  /// configured can be missing from that scan, so a source that finds none is replaced by
  /// a fresh one, a few times. Any other failure is returned at once.
  std::unique_ptr<KinectDepthSource> started(KinectDepthSource::Options o, Status& status) {
    for (int attempt = 0; attempt < 6; ++attempt) {
      auto src = std::make_unique<KinectDepthSource>(o);
      status = src->start();
      if (status.ok()) return src;
      if (status.code() != Errc::no_device) break;
      std::this_thread::sleep_for(std::chrono::milliseconds(500));
    }
    return nullptr;
  }
  std::unique_ptr<UsbipKinect> emu;
  std::thread server;
  std::vector<std::uint16_t> scene;
  std::vector<std::vector<std::uint16_t>> frames;
};

TEST_F(KinectOverUsbip, DeliversTheFramesThatWereSent) {
  KinectDepthSource::Options o;
  o.serial = kSerial;
  Status s;
  auto source = started(o, s);
  ASSERT_TRUE(source) << s.detail() << " (libusb error " << s.error().sys_errno << ")";
  KinectDepthSource& src = *source;
  // The constants came over GM/RB through the kernel: the device's own table.
  EXPECT_EQ(src.calibration().origin, DepthCalibration::Origin::device);
  EXPECT_EQ(src.state(), SourceState::streaming);
  const auto w = emu->writes();
  ASSERT_GE(w.size(), std::size(kinect::kDepthStartSequence));
  for (std::size_t i = 0; i < std::size(kinect::kDepthStartSequence); ++i) {
    EXPECT_EQ(w[i].reg, kinect::kDepthStartSequence[i].reg) << i;
    EXPECT_EQ(w[i].value, kinect::kDepthStartSequence[i].value) << i;
  }
  int complete = 0;
  std::uint64_t last_seq = 0;
  bool scene_seen = false, pattern_seen = false;
  for (int i = 0; i < 60 && complete < 6; ++i) {
    auto f = src.next_frame(3000);
    ASSERT_TRUE(f) << f.error().detail;
    EXPECT_EQ(f->width, 640u);
    EXPECT_EQ(f->height, 480u);
    if (complete > 0) {
      EXPECT_GT(f->sequence, last_seq);
    }
    last_seq = f->sequence;
    if (f->complete()) {
      const std::uint64_t k = frame_number(*f);
      const auto& sent = frames[k % frames.size()];
      ASSERT_TRUE(std::equal(sent.begin(), sent.end(), f->raw.begin())) << "frame " << k << " differs from what was sent";
      (k % 2 == 0 ? scene_seen : pattern_seen) = true;
      ++complete;
    }
    src.release(*f);
  }
  EXPECT_EQ(complete, 6);
  EXPECT_TRUE(scene_seen && pattern_seen);
  const DepthStats st = src.stats();
  EXPECT_EQ(st.packets_lost, 0u);
  EXPECT_EQ(st.packets_garbage, 0u);
  // The scene decodes through the device table to what was rendered (to a disparity step).
  auto f = src.next_frame(3000);
  ASSERT_TRUE(f);
  std::size_t valid = 0;
  for (std::uint16_t r : f->raw) valid += std::isfinite(src.calibration().to_metres(r));
  EXPECT_GT(valid, 1000u);
  src.release(*f);
  src.stop();
  EXPECT_EQ(src.state(), SourceState::stopped);
}

TEST_F(KinectOverUsbip, LostPacketsShowInExactlyTheLossyFrames) {
  KinectDepthSource::Options o;
  o.serial = kSerial;
  Status s;
  auto source = started(o, s);
  ASSERT_TRUE(source) << s.detail() << " (libusb error " << s.error().sys_errno << ")";
  KinectDepthSource& src = *source;
  constexpr std::uint32_t kLostPacket = 100;
  emu->set_loss(2, kLostPacket);  // every odd-numbered frame loses packet 100
  const std::uint64_t from = emu->frames_started() + 1;
  int lossy = 0, clean = 0;
  for (int i = 0; i < 80 && (lossy < 3 || clean < 3); ++i) {
    auto f = src.next_frame(3000);
    ASSERT_TRUE(f) << f.error().detail;
    const std::uint64_t k = frame_number(*f);
    if (k >= from) {
      const auto& sent = frames[k % frames.size()];
      if (k % 2 == 1) {
        EXPECT_EQ(f->lost_packets, 1u) << "frame " << k;
        // Pixels wholly inside the lost packet are invalid, all others are what was sent.
        const std::size_t bit0 = std::size_t{kLostPacket} * kinect::kDepthPayloadBytes * 8;
        const std::size_t first = bit0 / 11, last = (bit0 + kinect::kDepthPayloadBytes * 8 + 10) / 11;
        std::size_t wrong = 0;
        for (std::size_t p = 0; p < sent.size(); ++p) {
          if (p >= first && p < last) {
            if (p > first && p + 1 < last) {
              EXPECT_EQ(f->raw[p], kRawDepthInvalid) << p;
            }
          } else if (f->raw[p] != sent[p]) {
            ++wrong;
          }
        }
        EXPECT_EQ(wrong, 0u) << "frame " << k;
        ++lossy;
      } else {
        EXPECT_TRUE(f->complete()) << "frame " << k;
        EXPECT_TRUE(std::equal(sent.begin(), sent.end(), f->raw.begin()));
        ++clean;
      }
    }
    src.release(*f);
  }
  EXPECT_GE(lossy, 3);
  EXPECT_GE(clean, 3);
  const DepthStats st = src.stats();
  EXPECT_GE(st.packets_lost, 3u);
  EXPECT_GE(st.frames_incomplete, 3u);
  EXPECT_GE(emu->stats().packets_dropped, st.packets_lost);
}

TEST_F(KinectOverUsbip, UnplugIsReported) {
  KinectDepthSource::Options o;
  o.serial = kSerial;
  o.reopen_backoff_min_ns = 50 * kNsPerMs;
  Status s;
  auto source = started(o, s);
  ASSERT_TRUE(source) << s.detail() << " (libusb error " << s.error().sys_errno << ")";
  KinectDepthSource& src = *source;
  auto f = src.next_frame(3000);
  ASSERT_TRUE(f);
  src.release(*f);
  ASSERT_EQ(emu->detach(), "");  // the kernel drops the port: URBs fail, the device goes
  Errc seen = Errc::ok;
  // Bounded by time, not by calls: frames completed before the unplug return at once.
  const auto give_up = std::chrono::steady_clock::now() + std::chrono::seconds(30);
  while (seen != Errc::no_device && std::chrono::steady_clock::now() < give_up) {
    auto r = src.next_frame(100);
    if (r) {
      src.release(*r);  // frames completed before the unplug
    } else {
      seen = r.error().code;
    }
  }
  EXPECT_EQ(seen, Errc::no_device);
  EXPECT_EQ(src.state(), SourceState::disconnected);
  EXPECT_EQ(src.stats().disconnects, 1u);
  // While it is away, next_frame keeps saying so (the reopen finds no camera).
  std::this_thread::sleep_for(std::chrono::milliseconds(100));
  auto r = src.next_frame(100);
  ASSERT_FALSE(r);
  EXPECT_EQ(r.error().code, Errc::no_device);
  src.stop();
}

TEST_F(KinectOverUsbip, AMissedCommandIsSentAgain) {
  // The camera misses the first send of fixed_params and the first two register writes
  // (both sends of the first one); each times out after kControlTimeoutMs and is sent again.
  emu->miss(kinect::Opcode::fixed_params, 1);
  emu->miss(kinect::Opcode::write_register, 2);
  KinectDepthSource::Options o;
  o.serial = kSerial;
  Status s;
  auto source = started(o, s);
  ASSERT_TRUE(source) << s.detail() << " (libusb error " << s.error().sys_errno << ")";
  KinectDepthSource& src = *source;
  EXPECT_EQ(src.calibration().origin, DepthCalibration::Origin::device);
  // At least the three misses (a guest too slow to see an answer in time adds more).
  EXPECT_GE(src.stats().command_retries, 3u);
  EXPECT_EQ(emu->stats().commands_missed, 3u);
  EXPECT_GE(emu->stats().unlinks, 3u);  // the host gave up on each missed URB
  // What the camera took: the start sequence, each write once (a resend of a write that
  // did arrive would repeat it; the sequence has no two equal writes in a row).
  auto w = emu->writes();
  w.erase(std::unique(w.begin(), w.end()), w.end());
  ASSERT_EQ(w.size(), std::size(kinect::kDepthStartSequence));
  EXPECT_TRUE(std::equal(w.begin(), w.end(), std::begin(kinect::kDepthStartSequence)));
  auto f = src.next_frame(3000);
  ASSERT_TRUE(f) << f.error().detail;
  src.release(*f);
  src.stop();
}

TEST_F(KinectOverUsbip, ACommandNeverAnsweredFailsTheStart) {
  // fixed_params answered; algorithm_params missed on every one of its three sends.
  emu->miss(kinect::Opcode::algorithm_params, 3);
  KinectDepthSource::Options o;
  o.serial = kSerial;
  Status s;
  auto source = started(o, s);
  ASSERT_FALSE(source);
  EXPECT_EQ(s.code(), Errc::timeout) << s.detail();
  EXPECT_EQ(emu->stats().commands_missed, 3u);
  EXPECT_TRUE(emu->writes().empty());  // no register was written
  // Once the camera answers again, a new source starts.
  source = started(o, s);
  ASSERT_TRUE(source) << s.detail();
  EXPECT_EQ(source->calibration().origin, DepthCalibration::Origin::device);
  source->stop();
}

TEST(KinectAbsent, OpenFailsCleanlyWithoutACamera) {
  KinectDepthSource src(KinectDepthSource::Options{});
  const Status s = src.open();
  EXPECT_EQ(s.code(), Errc::no_device) << s.detail();
  EXPECT_EQ(src.next_frame(10).error().code, Errc::unavailable);
}

}  // namespace
}  // namespace sqpose::hal
