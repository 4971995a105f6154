// SPDX-License-Identifier: BSD-3-Clause
// Test support: a scripted V4L2 capture driver behind the V4l2Syscalls seam. It keeps
// the state a vb2 queue keeps (formats, buffers, queued list, streaming), fills a buffer
// only when the script says a frame arrives, and can be unplugged (every call then fails
// as the kernel fails them: ENODEV, POLLERR|POLLHUP, and the node disappears) and replugged.
#pragma once

#include <fcntl.h>
#include <linux/videodev2.h>
#include <poll.h>

#include <cerrno>
#include <cstring>
#include <deque>
#include <map>
#include <vector>

#include "sqpose/hal/v4l2_syscalls.hpp"

namespace sqpose::hal::test {

struct ScriptedFrame {
  std::uint32_t sequence = 0;
  std::uint32_t bytesused = 0;  ///< 0 = a full image
  bool error = false;
  bool monotonic = true;
  std::int64_t timestamp_us = 0;
};

class FakeV4l2Driver final : public V4l2Syscalls {
 public:
  // ---- configuration ----
  std::string node = "/dev/v4l/by-id/usb-fake-video-index0";
  bool present = true;
  bool capture_capable = true;
  bool offer_grey = true;
  std::uint32_t max_width = 640, max_height = 480;
  std::uint32_t buffers_granted = 4;
  std::uint32_t extra_stride = 0;  ///< Row padding the driver insists on.

  // ---- script ----
  std::deque<ScriptedFrame> frames;
  void unplug() {
    present = false;
    unplugged = true;
  }
  void replug() {
    present = true;
    unplugged = false;
  }

  // ---- observations ----
  int open_attempts = 0, opens = 0, closes = 0, mmaps = 0, munmaps = 0, streamons = 0, qbufs = 0;
  bool streaming = false;
  std::deque<std::uint32_t> queued;

  static std::uint8_t pixel(std::uint32_t sequence, std::size_t i) {
    return static_cast<std::uint8_t>(sequence * 31 + i * 7);
  }
  std::uint32_t size_image() const { return stride() * height_; }

  // ---- V4l2Syscalls ----
  int open(const char* path, int) override {
    ++open_attempts;
    if (!present || node != path) return -ENOENT;
    ++opens;
    fd_open_ = true;
    return kFd;
  }
  int close(int) override {
    ++closes;
    fd_open_ = false;
    streaming = false;
    queued.clear();
    return 0;
  }
  int ioctl(int fd, unsigned long request, void* arg) override {
    if (fd != kFd || !fd_open_) return -EBADF;
    if (unplugged) return -ENODEV;
    switch (request) {
      case VIDIOC_QUERYCAP: {
        auto* c = static_cast<v4l2_capability*>(arg);
        std::memset(c, 0, sizeof *c);
        c->capabilities = V4L2_CAP_DEVICE_CAPS | V4L2_CAP_VIDEO_CAPTURE | V4L2_CAP_META_CAPTURE |
                          V4L2_CAP_STREAMING;
        c->device_caps = (capture_capable ? V4L2_CAP_VIDEO_CAPTURE : V4L2_CAP_META_CAPTURE) |
                         V4L2_CAP_STREAMING;
        return 0;
      }
      case VIDIOC_S_FMT: {
        auto* f = static_cast<v4l2_format*>(arg);
        if (f->type != V4L2_BUF_TYPE_VIDEO_CAPTURE) return -EINVAL;
        auto& p = f->fmt.pix;
        // Like real drivers: adjust rather than refuse.
        if (p.pixelformat != V4L2_PIX_FMT_YUYV && !(offer_grey && p.pixelformat == V4L2_PIX_FMT_GREY)) {
          p.pixelformat = V4L2_PIX_FMT_YUYV;
        }
        if (p.width > max_width) p.width = max_width;
        if (p.height > max_height) p.height = max_height;
        bpp_ = p.pixelformat == V4L2_PIX_FMT_YUYV ? 2 : 1;
        width_ = p.width;
        height_ = p.height;
        p.bytesperline = stride();
        p.sizeimage = size_image();
        return 0;
      }
      case VIDIOC_REQBUFS: {
        auto* r = static_cast<v4l2_requestbuffers*>(arg);
        if (r->memory != V4L2_MEMORY_MMAP) return -EINVAL;
        r->count = r->count < buffers_granted ? r->count : buffers_granted;
        // Old buffers stay alive: a consumer may still hold a view into one (see unplug).
        for (auto& m : memory_) graveyard_.push_back(std::move(m));
        memory_.assign(r->count, std::vector<std::uint8_t>(size_image()));
        return 0;
      }
      case VIDIOC_QUERYBUF: {
        auto* b = static_cast<v4l2_buffer*>(arg);
        if (b->index >= memory_.size()) return -EINVAL;
        b->length = static_cast<std::uint32_t>(memory_[b->index].size());
        b->m.offset = b->index * 0x100000u;
        return 0;
      }
      case VIDIOC_QBUF: {
        auto* b = static_cast<v4l2_buffer*>(arg);
        if (b->index >= memory_.size()) return -EINVAL;
        for (std::uint32_t q : queued) {
          if (q == b->index) return -EINVAL;  // already queued
        }
        queued.push_back(b->index);
        ++qbufs;
        return 0;
      }
      case VIDIOC_DQBUF: {
        auto* b = static_cast<v4l2_buffer*>(arg);
        if (!streaming || queued.empty() || frames.empty()) return -EAGAIN;
        const ScriptedFrame s = frames.front();
        frames.pop_front();
        const std::uint32_t index = queued.front();
        queued.pop_front();
        auto& mem = memory_[index];
        for (std::size_t i = 0; i < mem.size(); ++i) mem[i] = pixel(s.sequence, i);
        b->index = index;
        b->sequence = s.sequence;
        b->bytesused = s.bytesused ? s.bytesused : size_image();
        b->flags = (s.error ? V4L2_BUF_FLAG_ERROR : 0) |
                   (s.monotonic ? V4L2_BUF_FLAG_TIMESTAMP_MONOTONIC : V4L2_BUF_FLAG_TIMESTAMP_COPY);
        b->timestamp.tv_sec = s.timestamp_us / 1'000'000;
        b->timestamp.tv_usec = s.timestamp_us % 1'000'000;
        return 0;
      }
      case VIDIOC_STREAMON:
        streaming = true;
        ++streamons;
        return 0;
      case VIDIOC_STREAMOFF:
        streaming = false;
        queued.clear();
        return 0;
      default:
        return -ENOTTY;
    }
  }
  void* mmap(std::size_t length, int fd, std::int64_t offset, int* err) override {
    const std::size_t index = static_cast<std::size_t>(offset / 0x100000);
    if (fd != kFd || unplugged || index >= memory_.size() || length != memory_[index].size()) {
      *err = unplugged ? ENODEV : EINVAL;
      return nullptr;
    }
    ++mmaps;
    return memory_[index].data();
  }
  int munmap(void*, std::size_t) override {
    ++munmaps;
    return 0;
  }
  int poll(int fd, short, int, short* revents) override {
    if (fd != kFd) return -EBADF;
    if (unplugged) {
      *revents = POLLERR | POLLHUP | POLLPRI;
      return 1;
    }
    if (!streaming || queued.empty()) {
      *revents = POLLERR;  // what vb2 says when nothing is queued
      return 1;
    }
    if (frames.empty()) return 0;  // timeout (no real waiting: the script is the clock)
    *revents = POLLIN;
    return 1;
  }

 private:
  static constexpr int kFd = 42;
  std::uint32_t stride() const { return width_ * bpp_ + extra_stride; }
  bool fd_open_ = false;
  bool unplugged = false;
  std::uint32_t width_ = 0, height_ = 0, bpp_ = 2;
  std::vector<std::vector<std::uint8_t>> memory_;
  std::vector<std::vector<std::uint8_t>> graveyard_;
};

}  // namespace sqpose::hal::test
