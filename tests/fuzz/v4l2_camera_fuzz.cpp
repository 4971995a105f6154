// SPDX-License-Identifier: BSD-3-Clause
// V4l2Camera (hal/camera/v4l2) against a driver whose every answer comes from the input:
// capabilities, the format it adjusts to, buffer counts and lengths, DQBUF results (index,
// flags, bytesused, sequence, timestamp), errors, poll events, unplugs. The camera turns
// what the driver hands back into frames; this is the V4L2 frame path. The consumer side
// (next_frame / release / stop / start) is scripted by the input too.
// Invariants: a delivered frame lies inside one live mapping that is at least a full image
// long; its rows (bytes_per_line x height) fit in it; its slot is a buffer that was not
// already held; its timestamp is not negative; only mapped addresses are unmapped, each
// once; after destruction every mapping is gone (no leak, even for frames held across an
// unplug); nothing loops without bound on a driver that keeps answering EAGAIN.
#include <fcntl.h>
#include <linux/videodev2.h>
#include <poll.h>

#include <cerrno>
#include <cstdint>
#include <cstdlib>
#include <cstring>
#include <map>
#include <vector>

#include "fuzz_check.hpp"
#include "sqpose/hal/clock.hpp"
#include "sqpose/hal/v4l2_camera.hpp"

namespace {

using namespace sqpose;
using namespace sqpose::hal;

constexpr std::size_t kMaxMapping = std::size_t{4} << 20;  // the fake refuses larger buffers
constexpr int kFd = 42;

class FuzzDriver final : public V4l2Syscalls {
 public:
  FuzzDriver(FuzzInput& in, ManualClock& clock) : in_(in), clock_(clock) {}
  ~FuzzDriver() override {
    for (auto& [p, len] : maps_) std::free(p);
  }
  std::size_t live_mappings() const { return maps_.size(); }
  bool inside_mapping(const void* p, std::size_t n) const {
    for (const auto& [base, len] : maps_) {
      const auto* b = static_cast<const unsigned char*>(base);
      const auto* q = static_cast<const unsigned char*>(p);
      if (q >= b && q + n <= b + len) return true;
    }
    return false;
  }
  std::size_t mapping_length(const void* p) const {
    auto it = maps_.find(const_cast<void*>(p));
    return it == maps_.end() ? 0 : it->second;
  }

  int open(const char*, int) override {
    if (in_.remaining() == 0) return -ENOENT;
    const std::uint8_t b = in_.byte();
    if (b < 8) return b % 2 ? -ENODEV : -EACCES;
    if (open_) return -EBUSY;
    open_ = true;
    return kFd;
  }
  int close(int fd) override {
    FUZZ_CHECK(fd == kFd && open_);
    open_ = false;
    return 0;
  }
  int ioctl(int fd, unsigned long request, void* arg) override {
    FUZZ_CHECK(fd == kFd && open_);
    const std::uint8_t fail = in_.remaining() ? in_.byte() : 0xFF;  // input exhausted: errors
    if (fail >= 0xF0) return fail == 0xFF ? -ENODEV : (fail & 1) ? -EIO : -EINTR;
    switch (request) {
      case VIDIOC_QUERYCAP: {
        auto* c = static_cast<v4l2_capability*>(arg);
        c->capabilities = V4L2_CAP_VIDEO_CAPTURE | V4L2_CAP_STREAMING;
        if (fail & 0x80) c->capabilities = in_.u32();
        if (fail & 0x40) {
          c->capabilities |= V4L2_CAP_DEVICE_CAPS;
          c->device_caps = in_.u32();
        }
        return 0;
      }
      case VIDIOC_S_FMT: {
        auto* f = static_cast<v4l2_format*>(arg);
        const std::uint32_t bpp = f->fmt.pix.pixelformat == V4L2_PIX_FMT_YUYV ? 2 : 1;
        // A sane driver keeps the request (small images keep the fuzzer fast) ...
        f->fmt.pix.width = 32 + in_.byte();
        f->fmt.pix.height = 24 + in_.byte();
        f->fmt.pix.bytesperline = f->fmt.pix.width * bpp;
        f->fmt.pix.sizeimage = f->fmt.pix.bytesperline * f->fmt.pix.height;
        // ... an odd one says anything.
        if (fail & 0x01) f->fmt.pix.width = in_.u32();
        if (fail & 0x02) f->fmt.pix.height = in_.u32();
        if (fail & 0x04) f->fmt.pix.bytesperline = in_.u32();
        if (fail & 0x08) f->fmt.pix.sizeimage = in_.u32();
        if (fail & 0x10) f->fmt.pix.pixelformat = in_.u32();
        sizeimage_hint_ = f->fmt.pix.sizeimage;
        return 0;
      }
      case VIDIOC_REQBUFS: {
        auto* r = static_cast<v4l2_requestbuffers*>(arg);
        if (fail & 0x80) r->count = in_.u32() % 40;
        return 0;
      }
      case VIDIOC_QUERYBUF: {
        auto* b = static_cast<v4l2_buffer*>(arg);
        b->length = sizeimage_hint_;
        if (fail & 0x80) b->length = in_.u32();
        b->m.offset = b->index * 4096;
        return 0;
      }
      case VIDIOC_QBUF:
      case VIDIOC_STREAMON:
      case VIDIOC_STREAMOFF:
        return 0;
      case VIDIOC_DQBUF: {
        if (fail & 0x80) return -EAGAIN;
        auto* b = static_cast<v4l2_buffer*>(arg);
        b->index = in_.byte() % 6;  // 4 and 5 were never queued
        b->flags = (fail & 0x40) ? in_.u32() : V4L2_BUF_FLAG_TIMESTAMP_MONOTONIC;
        b->bytesused = (fail & 0x20) ? in_.u32() : 0xFFFFFFFFu;
        b->sequence = (fail & 0x10) ? in_.u32() : seq_++;
        b->timestamp.tv_sec = 100;
        b->timestamp.tv_usec = 0;
        if (fail & 0x08) {  // any 64-bit pattern
          const std::uint64_t bits = std::uint64_t{in_.u32()} | (std::uint64_t{in_.u32()} << 32);
          std::memcpy(&b->timestamp.tv_sec, &bits, sizeof bits);
        }
        if (fail & 0x04) b->timestamp.tv_usec = static_cast<std::int32_t>(in_.u32());
        return 0;
      }
      default:
        return -ENOTTY;
    }
  }
  void* mmap(std::size_t length, int fd, std::int64_t, int* err) override {
    FUZZ_CHECK(fd == kFd && open_);
    if (length == 0 || length > kMaxMapping) {
      *err = ENOMEM;
      return nullptr;
    }
    void* p = std::calloc(1, length);
    maps_[p] = length;
    return p;
  }
  int munmap(void* addr, std::size_t length) override {
    auto it = maps_.find(addr);
    FUZZ_CHECK(it != maps_.end());       // only what was mapped, only once
    FUZZ_CHECK(it->second == length);
    std::free(addr);
    maps_.erase(it);
    return 0;
  }
  int poll(int fd, short, int timeout_ms, short* revents) override {
    FUZZ_CHECK(fd == kFd && open_);
    FUZZ_CHECK(timeout_ms >= 0);
    if (in_.remaining() == 0) {  // nothing more happens: the wait times out
      clock_.advance_ms(timeout_ms);
      return 0;
    }
    const std::uint8_t b = in_.byte();
    clock_.advance_ms(b % 8 < timeout_ms ? b % 8 : timeout_ms);
    switch (b >> 5) {
      case 0: clock_.advance_ms(timeout_ms); return 0;
      case 1: return -EINTR;
      case 2: *revents = POLLERR; return 1;
      case 3: *revents = POLLHUP; return 1;
      default: *revents = POLLIN; return 1;
    }
  }
 private:
  FuzzInput& in_;
  ManualClock& clock_;
  bool open_ = false;
  std::uint32_t seq_ = 0;
  std::uint32_t sizeimage_hint_ = 0;
  std::map<void*, std::size_t> maps_;
};

}  // namespace

extern "C" int LLVMFuzzerTestOneInput(const std::uint8_t* data, std::size_t size) {
  FuzzInput in(data, size);
  ManualClock clock(1'000'000'000);
  FuzzDriver driver(in, clock);
  {
    V4l2Camera::Options o;
    o.requested.pixel_format = (in.byte() & 1) ? PixelFormat::grey : PixelFormat::yuyv;
    V4l2Camera cam(o, driver, clock);
    std::vector<CameraFrame> held;
    (void)cam.start();
    int steps = 0;
    while (in.remaining() > 0 && steps++ < 200) {
      const std::uint8_t op = in.byte();
      if (op < 160) {
        auto f = cam.next_frame(op % 50);
        if (!f) continue;
        const ImageFormat& fmt = f->format;
        FUZZ_CHECK(f->data.size() == fmt.size_image);
        FUZZ_CHECK(fmt.width > 0 && fmt.height > 0);
        FUZZ_CHECK(driver.inside_mapping(f->data.data(), f->data.size()));
        // A consumer walks rows: every row must lie inside the frame.
        FUZZ_CHECK(std::uint64_t{fmt.bytes_per_line} * fmt.height <= fmt.size_image);
        FUZZ_CHECK(std::uint64_t{fmt.width} * bytes_per_pixel(fmt.pixel_format) <= fmt.bytes_per_line);
        FUZZ_CHECK(f->slot < cam.buffer_count());
        for (const CameraFrame& h : held) FUZZ_CHECK(h.data.data() != f->data.data());  // not held twice
        FUZZ_CHECK(f->timestamp_ns >= 0);
        held.push_back(*f);
      } else if (op < 220) {
        if (held.empty()) continue;
        const std::size_t k = op % held.size();
        (void)cam.release(held[k]);
        held.erase(held.begin() + static_cast<std::ptrdiff_t>(k));
      } else if (op < 240) {
        cam.stop();  // held frames stay mapped until released
        (void)cam.start();
      } else {
        for (const CameraFrame& f : held) (void)cam.release(f);
        held.clear();
      }
    }
    // Frames still held when the camera goes away are the camera's to unmap.
  }
  FUZZ_CHECK(driver.live_mappings() == 0);
  return 0;
}
