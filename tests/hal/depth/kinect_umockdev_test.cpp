// SPDX-License-Identifier: BSD-3-Clause
// The real libusb Kinect backend (KinectDepthSource) against a userspace fake camera:
// umockdev supplies the sysfs device (045e:02ae, bcdDevice 0x010b, high speed, two iso IN
// endpoints) and this file answers usbfs ioctls as the camera would: string descriptors
// (the serial), the GM/RB control exchange (register writes, fixed params, const shift)
// and isochronous URBs on endpoint 0x82 carrying a synthetic depth packet stream (with
// zero-length idle packets, an optional lost packet). An "unplug" fails every URB with
// ESHUTDOWN/ENODEV; a "replug" lets the backend's reopen succeed.
// Runs only under umockdev's preload library (ctest sets LD_PRELOAD); skips otherwise.
#include <linux/ioctl.h>
#include <linux/usbdevice_fs.h>
#include <umockdev.h>

#include <algorithm>
#include <cerrno>
#include <cstdlib>
#include <cstring>
#include <deque>
#include <mutex>
#include <string>
#include <vector>

#include <gtest/gtest.h>

#include "depth_source_contract.hpp"
#include "kinect_stream.hpp"
#include "sqpose/hal/depth_source.hpp"
#include "sqpose/hal/kinect_depth_source.hpp"
#include "sqpose/hal/kinect_protocol.hpp"

namespace sqpose::hal {
namespace {

constexpr const char* kSerial = "A00364A11700045A";
constexpr const char* kDevNode = "/dev/bus/usb/001/011";

// Device, configuration, interface and two iso IN endpoints (wMaxPacketSize 0x0BC0:
// 2 x 960 bytes per microframe = the 1920-byte slots libfreenect reports).
constexpr const char* kDescription =
    "P: /devices/pci0000:00/usb1/1-1\n"
    "N: bus/usb/001/011\n"
    "E: SUBSYSTEM=usb\n"
    "E: DEVTYPE=usb_device\n"
    "E: DRIVER=usb\n"
    "E: BUSNUM=001\n"
    "E: DEVNUM=011\n"
    "E: DEVNAME=/dev/bus/usb/001/011\n"
    "A: busnum=1\\n\n"
    "A: devnum=11\\n\n"
    "A: speed=480\\n\n"
    "A: bConfigurationValue=1\\n\n"
    "H: descriptors=120100020000004" "05e04ae020b0101020301"
    "0902200001010080fa"
    "0904000002ffffff00"
    "07058101c00b01"
    "07058201c00b01\n";

class FakeKinect {
 public:
  FakeKinect() {
    testbed_ = umockdev_testbed_new();
    handler_ = umockdev_ioctl_base_new();
    g_signal_connect_after(handler_, "handle-ioctl", G_CALLBACK(&FakeKinect::on_ioctl), this);
    attached_ = umockdev_testbed_attach_ioctl(testbed_, kDevNode, handler_, nullptr);
    added_ = umockdev_testbed_add_from_string(testbed_, kDescription, nullptr);
    for (std::uint32_t k = 0; k < 64; ++k) frames_.push_back(kinect::test::pattern_frame(k % 4));
  }
  ~FakeKinect() {
    for (UMockdevIoctlData* d : flying_) umockdev_ioctl_data_unref(d);
    for (UMockdevIoctlData* d : done_) umockdev_ioctl_data_unref(d);
    g_clear_object(&handler_);
    g_clear_object(&testbed_);
  }
  bool ready() const { return attached_ && added_; }

  void set_unplugged(bool u) {
    std::lock_guard lock(mutex_);
    unplugged_ = u;
  }
  /// Every odd-numbered frame loses this packet (the device clock tells frames apart).
  void drop_packet(std::uint32_t index_in_frame) {
    std::lock_guard lock(mutex_);
    drop_index_ = index_in_frame;
  }
  std::vector<kinect::RegisterWrite> writes() {
    std::lock_guard lock(mutex_);
    return writes_;
  }
  const std::vector<std::uint16_t>& frame(std::uint32_t k) const { return frames_[k]; }
  int detaches() {
    std::lock_guard lock(mutex_);
    return detaches_;
  }
  /// The next `times` GM commands with opcode `op` are missed: their URBs never complete
  /// (the host times out and discards them) and they have no effect. Counted per opcode,
  /// so a send the host repeats for reasons of its own does not move the misses.
  void miss(kinect::Opcode op, unsigned times) {
    std::lock_guard lock(mutex_);
    miss_left_[static_cast<std::uint16_t>(op) & 0xff] = times;
  }
  int missed() {
    std::lock_guard lock(mutex_);
    return missed_;
  }
  /// The next `times` GM commands with opcode `op` are carried out, but their URBs never
  /// complete and each one's reply comes out only when the next command arrives, ahead of
  /// that one's: a slow camera whose answer the host stopped waiting for.
  void answer_late(kinect::Opcode op, unsigned times) {
    std::lock_guard lock(mutex_);
    late_left_[static_cast<std::uint16_t>(op) & 0xff] = times;
  }
  int late() {
    std::lock_guard lock(mutex_);
    return late_count_;
  }

 private:
  static gboolean on_ioctl(UMockdevIoctlBase*, UMockdevIoctlClient* client, gpointer self) {
    return static_cast<FakeKinect*>(self)->handle(client);
  }

  gboolean handle(UMockdevIoctlClient* client) {
    std::lock_guard lock(mutex_);
    const gulong request = umockdev_ioctl_client_get_request(client);
    UMockdevIoctlData* arg = umockdev_ioctl_client_get_arg(client);
    switch (request) {
      case USBDEVFS_GET_CAPABILITIES: {
        UMockdevIoctlData* d = umockdev_ioctl_data_resolve(arg, 0, sizeof(guint32), nullptr);
        *reinterpret_cast<guint32*>(d->data) =
            USBDEVFS_CAP_ZERO_PACKET | USBDEVFS_CAP_NO_PACKET_SIZE_LIM |
            USBDEVFS_CAP_REAP_AFTER_DISCONNECT;
        umockdev_ioctl_data_unref(d);
        umockdev_ioctl_client_complete(client, 0, 0);
        return TRUE;
      }
      case USBDEVFS_GETDRIVER: {
        // The kernel's gspca_kinect driver starts bound to the camera, as on a real host.
        if (!driver_bound_) {
          umockdev_ioctl_client_complete(client, -1, ENODATA);
          return TRUE;
        }
        UMockdevIoctlData* d = umockdev_ioctl_data_resolve(arg, 0, sizeof(usbdevfs_getdriver), nullptr);
        std::strcpy(reinterpret_cast<usbdevfs_getdriver*>(d->data)->driver, "gspca_kinect");
        umockdev_ioctl_data_unref(d);
        umockdev_ioctl_client_complete(client, 0, 0);
        return TRUE;
      }
      case USBDEVFS_IOCTL:  // USBDEVFS_DISCONNECT: detach the kernel driver
        if (!driver_bound_) {
          umockdev_ioctl_client_complete(client, -1, ENODATA);
          return TRUE;
        }
        driver_bound_ = false;
        ++detaches_;
        umockdev_ioctl_client_complete(client, 0, 0);
        return TRUE;
      case USBDEVFS_CLAIMINTERFACE:
      case USBDEVFS_RELEASEINTERFACE:
      case USBDEVFS_SETINTERFACE:
      case USBDEVFS_CLEAR_HALT:
        umockdev_ioctl_client_complete(client, 0, 0);
        return TRUE;
      case USBDEVFS_SUBMITURB:
        return submit(client, arg);
      case USBDEVFS_REAPURB:
      case USBDEVFS_REAPURBNDELAY: {
        if (done_.empty()) {
          umockdev_ioctl_client_complete(client, -1, EAGAIN);
          return TRUE;
        }
        UMockdevIoctlData* urb = done_.front();
        done_.pop_front();
        UMockdevIoctlData* ptr = umockdev_ioctl_data_resolve(arg, 0, sizeof(gpointer), nullptr);
        umockdev_ioctl_data_set_ptr(ptr, 0, urb);
        umockdev_ioctl_data_unref(ptr);
        umockdev_ioctl_data_unref(urb);
        umockdev_ioctl_client_complete(client, 0, 0);
        return TRUE;
      }
      case USBDEVFS_DISCARDURB: {
        const gulong addr = *reinterpret_cast<gulong*>(arg->data);
        for (auto it = flying_.begin(); it != flying_.end(); ++it) {
          if ((*it)->client_addr == addr) {
            reinterpret_cast<usbdevfs_urb*>((*it)->data)->status = -ENOENT;
            done_.push_back(*it);
            flying_.erase(it);
            umockdev_ioctl_client_complete(client, 0, 0);
            return TRUE;
          }
        }
        umockdev_ioctl_client_complete(client, -1, EINVAL);  // already completed
        return TRUE;
      }
      default:
        return FALSE;
    }
  }

  gboolean submit(UMockdevIoctlClient* client, UMockdevIoctlData* arg) {
    if (unplugged_) {
      umockdev_ioctl_client_complete(client, -1, ENODEV);
      return TRUE;
    }
    // The URB's size depends on its packet count. umockdev runs in this process, so the
    // client's URB can be read directly to learn it before resolving the right size once.
    const auto* h = *reinterpret_cast<const usbdevfs_urb* const*>(arg->data);
    const std::size_t packets =
        h->type == USBDEVFS_URB_TYPE_ISO ? static_cast<std::size_t>(h->number_of_packets) : 0;
    UMockdevIoctlData* urb_data = umockdev_ioctl_data_resolve(
        arg, 0, sizeof(usbdevfs_urb) + packets * sizeof(usbdevfs_iso_packet_desc), nullptr);
    auto* urb = reinterpret_cast<usbdevfs_urb*>(urb_data->data);
    UMockdevIoctlData* buf = umockdev_ioctl_data_resolve(
        urb_data, G_STRUCT_OFFSET(usbdevfs_urb, buffer), static_cast<gsize>(urb->buffer_length), nullptr);
    auto* bytes = static_cast<std::uint8_t*>(urb->buffer);
    urb->status = 0;
    urb->actual_length = 0;
    bool complete_now = true;
    if (urb->type == USBDEVFS_URB_TYPE_CONTROL) {
      complete_now = control(bytes, urb);
    } else if (urb->type == USBDEVFS_URB_TYPE_ISO && urb->endpoint == kinect::kEndpointDepth) {
      iso(bytes, urb);
    } else {
      complete_now = false;  // the video endpoint never delivers in this fake
    }
    umockdev_ioctl_data_unref(buf);
    if (complete_now) {
      done_.push_back(urb_data);
    } else {
      flying_.push_back(urb_data);
    }
    umockdev_ioctl_client_complete(client, 0, 0);
    return TRUE;
  }

  /// \return false for a missed command (its URB stays in flight).
  bool control(std::uint8_t* b, usbdevfs_urb* urb) {
    const std::uint8_t type = b[0], req = b[1];
    const std::uint16_t value = static_cast<std::uint16_t>(b[2] | (b[3] << 8));
    const std::uint16_t length = static_cast<std::uint16_t>(b[6] | (b[7] << 8));
    std::uint8_t* data = b + 8;
    std::vector<std::uint8_t> out;
    if (type == 0x80 && req == 6 && (value >> 8) == 3) {  // GET_DESCRIPTOR(string)
      if ((value & 0xFF) == 0) {
        out = {4, 3, 0x09, 0x04};
      } else {
        out = {0, 3};
        for (const char* c = kSerial; *c; ++c) {
          out.push_back(static_cast<std::uint8_t>(*c));
          out.push_back(0);
        }
        out[0] = static_cast<std::uint8_t>(out.size());
      }
    } else if (type == kinect::kCmdRequestType && req == 0) {  // a GM command
      const std::uint8_t op = length >= 6 ? data[4] : 0;  // the opcode's low byte
      if (miss_left_[op] > 0) {
        --miss_left_[op];
        ++missed_;
        return false;
      }
      if (!late_.empty()) {  // a late answer comes out ahead of this command's
        replies_.push_back(std::move(late_));
        late_.clear();
      }
      gm(data, length);
      if (late_left_[op] > 0 && !replies_.empty()) {
        --late_left_[op];
        late_ = std::move(replies_.back());
        replies_.pop_back();
        ++late_count_;
        return false;
      }
      urb->actual_length = length;
      return true;
    } else if (type == kinect::kReplyRequestType && req == 0) {  // the oldest RB reply
      if (!replies_.empty()) {
        out = std::move(replies_.front());
        replies_.pop_front();
      }
    }
    const std::size_t n = out.size() < length ? out.size() : length;
    if (n > 0) std::memcpy(data, out.data(), n);  // (an empty reply has no data())
    urb->actual_length = static_cast<int>(n);
    return true;
  }

  void gm(const std::uint8_t* d, std::size_t n) {
    if (n < 8 || d[0] != 'G' || d[1] != 'M') return;
    const std::uint16_t cmd = static_cast<std::uint16_t>(d[4] | (d[5] << 8));
    const std::uint16_t tag = static_cast<std::uint16_t>(d[6] | (d[7] << 8));
    std::vector<std::uint8_t> payload;
    if (cmd == 0x03 && n >= 12) {
      writes_.push_back({static_cast<std::uint16_t>(d[8] | (d[9] << 8)),
                         static_cast<std::uint16_t>(d[10] | (d[11] << 8))});
      payload = {0, 0};
    } else if (cmd == 0x04) {
      payload.assign(322, 0);
      const float zp[] = {7.5f, 2.4f, 120.0f, 0.1042f};
      std::memcpy(&payload[kinect::kFixedParamsZeroPlaneOffset], zp, sizeof zp);
    } else if (cmd == 0x16) {
      payload = {200, 0, 0, 0};  // const_shift 200
    } else {
      return;  // unknown command: no reply, the host times out
    }
    std::vector<std::uint8_t> reply = {'R', 'B', static_cast<std::uint8_t>(payload.size() / 2), 0,
                                       static_cast<std::uint8_t>(cmd), static_cast<std::uint8_t>(cmd >> 8),
                                       static_cast<std::uint8_t>(tag), static_cast<std::uint8_t>(tag >> 8)};
    reply.insert(reply.end(), payload.begin(), payload.end());
    replies_.push_back(std::move(reply));
  }

  void iso(std::uint8_t* b, usbdevfs_urb* urb) {
    std::size_t offset = 0;
    int total = 0;
    for (int i = 0; i < urb->number_of_packets; ++i) {
      usbdevfs_iso_packet_desc& d = urb->iso_frame_desc[i];
      d.status = 0;
      d.actual_length = 0;
      if (i % 8 != 7) {  // every eighth microframe is idle (a zero-length packet)
        if (stream_.empty()) refill();
        const kinect::test::Packet& p = stream_.front();
        std::memcpy(b + offset, p.data(), p.size());
        d.actual_length = static_cast<unsigned>(p.size());
        total += static_cast<int>(p.size());
        stream_.pop_front();
      }
      offset += d.length;
    }
    urb->actual_length = total;
  }

  void refill() {
    auto ps = kinect::test::frame_packets(frames_[frame_k_ % frames_.size()], seq_,
                                          1000 + frame_k_ * kinect::kDepthFramePeriodTicks);
    const bool odd = frame_k_ % 2 == 1;
    ++frame_k_;
    for (std::uint32_t i = 0; i < ps.size(); ++i) {
      if (odd && i == drop_index_) continue;  // odd frames lose this packet
      stream_.push_back(std::move(ps[i]));
    }
  }

  UMockdevTestbed* testbed_ = nullptr;
  UMockdevIoctlBase* handler_ = nullptr;
  bool attached_ = false, added_ = false;
  std::mutex mutex_;
  bool unplugged_ = false;
  bool driver_bound_ = true;
  int detaches_ = 0;
  unsigned miss_left_[256] = {};  // per opcode (low byte): sends still to miss
  unsigned late_left_[256] = {};  // per opcode: sends still to answer late
  int missed_ = 0;
  std::deque<std::vector<std::uint8_t>> replies_;  // RB replies not read yet, oldest first
  std::vector<std::uint8_t> late_;                  // a late command's reply, held back
  int late_count_ = 0;
  std::vector<kinect::RegisterWrite> writes_;
  std::deque<UMockdevIoctlData*> flying_, done_;
  std::vector<std::vector<std::uint16_t>> frames_;
  std::deque<kinect::test::Packet> stream_;
  std::uint32_t frame_k_ = 0;
  std::uint8_t seq_ = 0;
  std::uint32_t drop_index_ = UINT32_MAX;
};

class KinectUmockdev : public ::testing::Test {
 protected:
  void SetUp() override {
    // umockdev_in_mock_environment() answers false on this Debian build even under the
    // preload, so look for the preload library itself.
    const char* preload = std::getenv("LD_PRELOAD");
    if (preload == nullptr || std::strstr(preload, "libumockdev-preload") == nullptr) {
      GTEST_SKIP() << "not running under umockdev: run through ctest, which sets "
                      "LD_PRELOAD=libumockdev-preload.so";
    }
    fake = std::make_unique<FakeKinect>();
    ASSERT_TRUE(fake->ready());
  }
  KinectDepthSource::Options options(const char* serial = kSerial) {
    KinectDepthSource::Options o;
    o.serial = serial;
    return o;
  }
  std::unique_ptr<FakeKinect> fake;
};

TEST_F(KinectUmockdev, ListsTheCameraWithItsSerial) {
  KinectInfo info[4];
  auto n = KinectDepthSource::list(info);
  ASSERT_TRUE(n.has_value());
  ASSERT_EQ(*n, 1u);
  EXPECT_EQ(info[0].bcd_device, 0x010b);
  EXPECT_STREQ(info[0].serial, kSerial);
}

TEST_F(KinectUmockdev, OpensOnlyTheRequestedSerialAndReadsItsCalibration) {
  KinectDepthSource other(options("NOT-THIS-ONE"));
  EXPECT_EQ(other.open().code(), Errc::no_device);

  KinectDepthSource src(options());
  const Status s = src.open();
  ASSERT_TRUE(s.ok()) << to_string(s.code()) << ": " << s.detail() << " (" << s.error().sys_errno << ")";
  EXPECT_EQ(fake->detaches(), 1);  // gspca_kinect was detached before the claim
  EXPECT_EQ(src.calibration().origin, DepthCalibration::Origin::device);
  EXPECT_NEAR(src.calibration().to_metres(800), 1.19f, 0.02f);
}

TEST_F(KinectUmockdev, StreamsFramesThroughIsoTransfers) {
  KinectDepthSource src(options());
  ASSERT_TRUE(src.start().ok());
  EXPECT_EQ(src.state(), SourceState::streaming);
  int good = 0;
  for (int i = 0; i < 8 && good < 3; ++i) {
    auto f = src.next_frame(5000);
    ASSERT_TRUE(f.has_value()) << to_string(f.error().code);
    EXPECT_TRUE(f->complete());
    // Frames cycle through four patterns; the device clock says which one this is.
    const std::uint32_t k = static_cast<std::uint32_t>(
        (f->device_ticks - 1000) / kinect::kDepthFramePeriodTicks);
    EXPECT_TRUE(std::equal(f->raw.begin(), f->raw.end(), fake->frame(k % 4).begin()));
    src.release(*f);
    ++good;
  }
  EXPECT_EQ(good, 3);
  src.stop();
  // The documented start sequence went out in order, then the stop.
  const auto w = fake->writes();
  ASSERT_EQ(w.size(), std::size(kinect::kDepthStartSequence) + 1);
  for (std::size_t i = 0; i < std::size(kinect::kDepthStartSequence); ++i) {
    EXPECT_EQ(w[i].reg, kinect::kDepthStartSequence[i].reg) << i;
    EXPECT_EQ(w[i].value, kinect::kDepthStartSequence[i].value) << i;
  }
  EXPECT_EQ(w.back().reg, kinect::reg::kDepthStream);
  EXPECT_EQ(w.back().value, 0);
  EXPECT_EQ(src.state(), SourceState::stopped);
}

TEST_F(KinectUmockdev, HostTimeIsTheEndOfFramePacketsMicroframe) {
  ManualClock clock(1'000'000'000);  // frozen: every transfer "completes" at this instant
  KinectDepthSource src(options(), clock);
  ASSERT_TRUE(src.start().ok());
  for (int i = 0; i < 3; ++i) {
    auto f = src.next_frame(5000);
    ASSERT_TRUE(f.has_value());
    // Where frame k's end packet sits in the fake's stream: 14 data packets per 16-slot
    // transfer (slots 7 and 15 idle), so it was followed by a known number of slots.
    const std::uint64_t k = (f->device_ticks - 1000) / kinect::kDepthFramePeriodTicks;
    const std::uint64_t n = kinect::kDepthPacketsPerFrame * (k + 1) - 1;  // data packet index
    const std::uint64_t j = n % 14;
    const std::uint64_t slot = j < 7 ? j : j + 1;
    EXPECT_EQ(clock.now_ns() - f->host_ns, static_cast<MonoNs>(15 - slot) * 125'000) << k;
    src.release(*f);
  }
}

TEST_F(KinectUmockdev, ALostPacketIsReportedInItsFrame) {
  fake->drop_packet(77);
  KinectDepthSource src(options());
  ASSERT_TRUE(src.start().ok());
  int odd = 0, even = 0;
  const auto hole = kinect::test::pixels_inside_packet(77, kinect::kDepthPayloadBytes);
  for (int i = 0; i < 12 && (odd == 0 || even == 0); ++i) {
    auto f = src.next_frame(5000);
    ASSERT_TRUE(f.has_value());
    const std::uint64_t k = (f->device_ticks - 1000) / kinect::kDepthFramePeriodTicks;
    if (k % 2 == 1) {
      ++odd;
      EXPECT_EQ(f->lost_packets, 1u);
      EXPECT_FALSE(f->complete());
      for (std::size_t p = hole.first; p < hole.last; ++p) ASSERT_EQ(f->raw[p], kRawDepthInvalid);
    } else {
      ++even;
      EXPECT_TRUE(f->complete());
      EXPECT_EQ(f->raw[hole.first], fake->frame(static_cast<std::uint32_t>(k % 4))[hole.first]);
    }
    src.release(*f);
  }
  EXPECT_GT(odd, 0);
  EXPECT_GT(even, 0);
  EXPECT_GE(src.stats().packets_lost, 1u);
}

TEST_F(KinectUmockdev, UnplugIsReportedAndTheCameraIsReopenedWhenItReturns) {
  ManualClock clock;
  KinectDepthSource src(options(), clock);
  ASSERT_TRUE(src.start().ok());
  auto f = src.next_frame(5000);
  ASSERT_TRUE(f.has_value());
  src.release(*f);

  fake->set_unplugged(true);
  Errc code = Errc::ok;
  for (int i = 0; i < 200 && code != Errc::no_device; ++i) {
    auto r = src.next_frame(100);
    if (r) {
      src.release(*r);  // frames completed before the unplug still come out
    } else {
      code = r.error().code;
    }
  }
  ASSERT_EQ(code, Errc::no_device);
  EXPECT_EQ(src.state(), SourceState::disconnected);
  EXPECT_EQ(src.next_frame(0).error().code, Errc::no_device);  // reopen fails: still gone

  fake->set_unplugged(false);
  clock.advance_ms(10'000);  // past the back-off
  bool back = false;
  for (int i = 0; i < 50 && !back; ++i) {
    auto r = src.next_frame(1000);
    if (r) {
      back = true;
      src.release(*r);
    }
  }
  EXPECT_TRUE(back);
  EXPECT_EQ(src.state(), SourceState::streaming);
  EXPECT_EQ(src.stats().disconnects, 1u);
}

}  // namespace

// ---- the DepthSource contract on the real backend and the fake camera ----
namespace {
bool under_umockdev() {
  const char* preload = std::getenv("LD_PRELOAD");
  return preload != nullptr && std::strstr(preload, "libumockdev-preload") != nullptr;
}

TEST_F(KinectUmockdev, AMissedCommandIsSentAgain) {
  // The camera misses the first send of fixed_params and both first sends of the first
  // register write; each times out after kControlTimeoutMs and is sent again.
  fake->miss(kinect::Opcode::fixed_params, 1);
  fake->miss(kinect::Opcode::write_register, 2);
  KinectDepthSource src(options());
  const Status s = src.start();
  ASSERT_TRUE(s.ok()) << to_string(s.code()) << ": " << s.detail();
  EXPECT_EQ(fake->missed(), 3);
  EXPECT_GE(src.stats().command_retries, 3u);  // (more if the host was too slow besides)
  EXPECT_EQ(src.calibration().origin, DepthCalibration::Origin::device);
  const auto w = fake->writes();  // the start sequence, each write once
  ASSERT_EQ(w.size(), std::size(kinect::kDepthStartSequence));
  EXPECT_TRUE(std::equal(w.begin(), w.end(), std::begin(kinect::kDepthStartSequence)));
  auto f = src.next_frame(2000);
  ASSERT_TRUE(f) << f.error().detail;
  src.release(*f);
  src.stop();
}

TEST_F(KinectUmockdev, ALateAnswerToACommandSentAgainIsNotTakenForTheNextOnesAnswer) {
  // fixed_params (command 0) is answered late: the host times out and sends it again; the
  // camera then answers both sends, in order. The first answer is the resend's (the same
  // tag and command); the second must not be taken for algorithm_params' answer.
  fake->answer_late(kinect::Opcode::fixed_params, 1);
  KinectDepthSource src(options());
  const Status s = src.start();
  ASSERT_TRUE(s.ok()) << to_string(s.code()) << ": " << s.detail();
  EXPECT_EQ(fake->late(), 1);
  EXPECT_GE(src.stats().command_retries, 1u);
  EXPECT_EQ(src.calibration().origin, DepthCalibration::Origin::device);  // const_shift read
  EXPECT_NEAR(src.calibration().to_metres(800), 1.19f, 0.02f);
  const auto w = fake->writes();
  ASSERT_EQ(w.size(), std::size(kinect::kDepthStartSequence));
  EXPECT_TRUE(std::equal(w.begin(), w.end(), std::begin(kinect::kDepthStartSequence)));
  src.stop();
}

TEST_F(KinectUmockdev, ACameraThatAnswersNoCommandFailsToStartAndIsNotAskedToStop) {
  // algorithm_params missed on all three sends: open() fails. Then the first register
  // write missed on all three: the stream fails to start, and the camera is not sent the
  // stop sequence. Then it answers.
  fake->miss(kinect::Opcode::algorithm_params, 3);
  fake->miss(kinect::Opcode::write_register, 3);
  KinectDepthSource src(options());
  const Status s = src.start();
  EXPECT_EQ(s.code(), Errc::timeout) << s.detail();
  EXPECT_EQ(fake->missed(), 3);
  EXPECT_EQ(src.state(), SourceState::stopped);
  EXPECT_EQ(src.next_frame(10).error().code, Errc::unavailable);
  const Status second = src.start();
  EXPECT_EQ(second.code(), Errc::timeout) << second.detail();
  EXPECT_EQ(fake->missed(), 6);
  EXPECT_EQ(src.state(), SourceState::stopped);
  EXPECT_TRUE(fake->writes().empty());  // no register written, not even a stop
  const Status third = src.start();
  ASSERT_TRUE(third.ok()) << third.detail();
  EXPECT_EQ(src.calibration().origin, DepthCalibration::Origin::device);
  const auto w = fake->writes();
  ASSERT_EQ(w.size(), std::size(kinect::kDepthStartSequence));
  EXPECT_EQ(w[0].reg, kinect::kDepthStartSequence[0].reg);
  src.stop();
}

class KinectHarness {
 public:
  bool SetUp() {
    if (!under_umockdev()) return false;
    fake_ = std::make_unique<FakeKinect>();
    if (!fake_->ready()) return false;
    KinectDepthSource::Options o;
    o.serial = kSerial;
    src_ = std::make_unique<KinectDepthSource>(o);
    return true;
  }
  DepthSource& source() { return *src_; }

 private:
  std::unique_ptr<FakeKinect> fake_;
  std::unique_ptr<KinectDepthSource> src_;  // destroyed before the fake
};
}  // namespace

namespace test {
INSTANTIATE_TYPED_TEST_SUITE_P(KinectOnUmockdev, DepthSourceContract, KinectHarness);
}  // namespace test
}  // namespace sqpose::hal
