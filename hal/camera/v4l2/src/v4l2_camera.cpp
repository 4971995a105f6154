// SPDX-License-Identifier: BSD-3-Clause
#include "sqpose/hal/v4l2_camera.hpp"

#include <fcntl.h>
#include <linux/videodev2.h>
#include <poll.h>

#include <cerrno>
#include <cstring>

namespace sqpose::hal {

namespace {

std::uint32_t fourcc(PixelFormat f) noexcept {
  return f == PixelFormat::yuyv ? V4L2_PIX_FMT_YUYV : V4L2_PIX_FMT_GREY;
}

bool is_unplug(int err) noexcept { return err == ENODEV || err == EIO || err == ENXIO; }

}  // namespace

V4l2Camera::V4l2Camera(Options options, V4l2Syscalls& sys, const Clock& clock)
    : options_(std::move(options)),
      sys_(sys),
      clock_(clock),
      reopen_(options_.reopen_backoff_min_ns, options_.reopen_backoff_max_ns) {}

V4l2Camera::~V4l2Camera() {
  stop();
  for (Buffer& o : orphans_) {
    if (o.data) sys_.munmap(o.data, o.length);
  }
}

Error V4l2Camera::node_error(Errc code, int err, const char* detail) const noexcept {
  return Error{code, err, detail}.with_context(options_.path);
}

int V4l2Camera::xioctl(unsigned long request, void* arg) noexcept {
  int r;
  do {
    r = sys_.ioctl(fd_.get(), request, arg);
  } while (r == -EINTR);
  return r;
}

std::uint32_t V4l2Camera::free_orphan_slots() const noexcept {
  std::uint32_t n = 0;
  for (const Buffer& o : orphans_) n += o.data == nullptr;
  return n;
}

Status V4l2Camera::open_device() {
  // Every buffer of the new stream may be held when it is torn down, and a held buffer
  // must stay mapped: without a free orphan slot for each, its mapping would be lost.
  if (free_orphan_slots() < capacity::kCameraBuffers) {
    return node_error(Errc::busy, 0, "too many frames held from before a stop or unplug; release them");
  }
  Status s = open_node();
  if (s.ok()) s = negotiate_format();
  if (s.ok()) s = map_buffers();
  if (s.ok()) {
    int type = V4L2_BUF_TYPE_VIDEO_CAPTURE;
    const int r = xioctl(VIDIOC_STREAMON, &type);
    if (r < 0) s = node_error(is_unplug(-r) ? Errc::no_device : Errc::io, -r, "STREAMON failed");
  }
  if (!s.ok()) {
    teardown();  // whatever was set up (nothing if the node did not open)
    return s;
  }
  have_sequence_ = false;
  state_ = SourceState::streaming;
  return Status();
}

Status V4l2Camera::open_node() {
  const int fd = sys_.open(options_.path.c_str(), O_RDWR | O_NONBLOCK | O_CLOEXEC);
  if (fd < 0) {
    if (fd == -ENOENT || fd == -ENODEV || fd == -ENXIO) {
      return node_error(Errc::not_found, -fd, "no such video device node");
    }
    if (fd == -EACCES || fd == -EPERM) return node_error(Errc::unavailable, -fd, "no permission on video node");
    if (fd == -EBUSY) return node_error(Errc::busy, -fd, "video node busy");
    return node_error(Errc::io, -fd, "cannot open video node");
  }
  fd_ = UniqueFd(fd, sys_);
  return Status();
}

Status V4l2Camera::negotiate_format() {
  v4l2_capability cap{};
  int r = xioctl(VIDIOC_QUERYCAP, &cap);
  if (r < 0) return node_error(Errc::unavailable, -r, "not a V4L2 device (QUERYCAP)");
  const std::uint32_t caps = (cap.capabilities & V4L2_CAP_DEVICE_CAPS) ? cap.device_caps : cap.capabilities;
  if (!(caps & V4L2_CAP_VIDEO_CAPTURE) || !(caps & V4L2_CAP_STREAMING)) {
    return node_error(Errc::unavailable, 0, "node is not a streaming video capture device");
  }

  v4l2_format fmt{};
  fmt.type = V4L2_BUF_TYPE_VIDEO_CAPTURE;
  fmt.fmt.pix.width = options_.requested.width;
  fmt.fmt.pix.height = options_.requested.height;
  fmt.fmt.pix.pixelformat = fourcc(options_.requested.pixel_format);
  fmt.fmt.pix.field = V4L2_FIELD_NONE;
  r = xioctl(VIDIOC_S_FMT, &fmt);
  if (r < 0) return node_error(is_unplug(-r) ? Errc::no_device : Errc::io, -r, "S_FMT failed");
  // Drivers adjust what they cannot do: what counts is what they read back.
  if (fmt.fmt.pix.pixelformat != fourcc(options_.requested.pixel_format)) {
    return node_error(Errc::unavailable, 0, "camera does not offer the requested pixel format");
  }
  const std::uint32_t bpp = bytes_per_pixel(options_.requested.pixel_format);
  // In 64 bits: a driver's 32-bit product may wrap and pass a check it fails.
  if (fmt.fmt.pix.width == 0 || fmt.fmt.pix.height == 0 ||
      fmt.fmt.pix.bytesperline < std::uint64_t{fmt.fmt.pix.width} * bpp ||
      fmt.fmt.pix.sizeimage < std::uint64_t{fmt.fmt.pix.bytesperline} * fmt.fmt.pix.height) {
    return node_error(Errc::unavailable, 0, "driver reported an inconsistent format");
  }
  format_.width = fmt.fmt.pix.width;
  format_.height = fmt.fmt.pix.height;
  format_.pixel_format = options_.requested.pixel_format;
  format_.bytes_per_line = fmt.fmt.pix.bytesperline;
  format_.size_image = fmt.fmt.pix.sizeimage;
  return Status();
}

Status V4l2Camera::map_buffers() {
  v4l2_requestbuffers req{};
  req.count = capacity::kCameraBuffers;
  req.type = V4L2_BUF_TYPE_VIDEO_CAPTURE;
  req.memory = V4L2_MEMORY_MMAP;
  int r = xioctl(VIDIOC_REQBUFS, &req);
  if (r < 0) return node_error(Errc::io, -r, "REQBUFS failed");
  if (req.count < 2) return node_error(Errc::unavailable, 0, "driver granted fewer than 2 buffers");
  const std::uint32_t count = req.count < capacity::kCameraBuffers ? req.count : capacity::kCameraBuffers;

  for (std::uint32_t i = 0; i < count; ++i) {
    v4l2_buffer b{};
    b.type = V4L2_BUF_TYPE_VIDEO_CAPTURE;
    b.memory = V4L2_MEMORY_MMAP;
    b.index = i;
    r = xioctl(VIDIOC_QUERYBUF, &b);
    if (r < 0) return node_error(Errc::io, -r, "QUERYBUF failed");
    if (b.length < format_.size_image) return node_error(Errc::unavailable, 0, "driver buffer smaller than an image");
    int err = 0;
    void* p = sys_.mmap(b.length, fd_.get(), b.m.offset, &err);
    if (!p) return node_error(Errc::io, err, "mmap of a video buffer failed");
    buffers_[i] = Buffer{p, b.length, false};
    buffer_count_ = i + 1;
  }
  for (std::uint32_t i = 0; i < buffer_count_; ++i) {
    const Status s = queue(i);
    if (!s.ok()) return s;
  }
  return Status();
}

Status V4l2Camera::queue(std::uint32_t index) noexcept {
  v4l2_buffer b{};
  b.type = V4L2_BUF_TYPE_VIDEO_CAPTURE;
  b.memory = V4L2_MEMORY_MMAP;
  b.index = index;
  const int r = xioctl(VIDIOC_QBUF, &b);
  if (r < 0) return node_error(is_unplug(-r) ? Errc::no_device : Errc::io, -r, "QBUF failed");
  buffers_[index].held = false;
  return Status();
}

void V4l2Camera::teardown() noexcept {
  if (fd_.valid()) {
    int type = V4L2_BUF_TYPE_VIDEO_CAPTURE;
    (void)sys_.ioctl(fd_.get(), VIDIOC_STREAMOFF, &type);  // fails after an unplug: fine
  }
  for (std::uint32_t i = 0; i < buffer_count_; ++i) {
    Buffer& b = buffers_[i];
    if (!b.data) continue;
    if (b.held) {
      // The consumer still reads it: unmap when it is released. open_device() kept a
      // free slot for every buffer of this stream.
      for (Buffer& o : orphans_) {
        if (!o.data) {
          o = b;
          break;
        }
      }
    } else {
      sys_.munmap(b.data, b.length);
    }
    b = Buffer{};
  }
  buffer_count_ = 0;
  fd_.reset();
}

Error V4l2Camera::device_lost(int err) noexcept {
  teardown();
  ++stats_.disconnects;
  state_ = SourceState::disconnected;
  reopen_.reset();
  (void)reopen_.fail(clock_.now_ns());
  return node_error(Errc::no_device, err, "camera unplugged");
}

Status V4l2Camera::start() {
  if (state_ == SourceState::streaming) return Status();
  return open_device();
}

void V4l2Camera::stop() noexcept {
  teardown();
  state_ = SourceState::stopped;
}

Result<CameraFrame> V4l2Camera::next_frame(int timeout_ms) {
  const MonoNs deadline = clock_.now_ns() + MonoNs{timeout_ms < 0 ? 0 : timeout_ms} * kNsPerMs;
  if (state_ == SourceState::stopped) return unexpected(node_error(Errc::unavailable, 0, "camera not started"));
  if (state_ == SourceState::disconnected) {
    if (const Status s = reopen(); !s.ok()) return unexpected(s.error());
  }

  for (;;) {
    std::uint32_t queued = 0;
    for (std::uint32_t i = 0; i < buffer_count_; ++i) queued += !buffers_[i].held;
    // vb2 reports POLLERR when nothing is queued: never poll with every buffer held.
    if (queued == 0) return unexpected(node_error(Errc::busy, 0, "every camera buffer is held; release frames"));

    short revents = 0;
    const int p = sys_.poll(fd_.get(), POLLIN, remaining_ms(clock_, deadline), &revents);
    if (p == -EINTR) continue;
    if (p < 0) return unexpected(node_error(Errc::io, -p, "poll on video node failed"));
    if (p == 0) {
      ++stats_.timeouts;
      return unexpected(node_error(Errc::timeout, 0, "no camera frame within the timeout"));
    }
    if (revents & (POLLERR | POLLHUP | POLLNVAL)) return unexpected(device_lost(ENODEV));

    v4l2_buffer b{};
    b.type = V4L2_BUF_TYPE_VIDEO_CAPTURE;
    b.memory = V4L2_MEMORY_MMAP;
    const int r = xioctl(VIDIOC_DQBUF, &b);
    if (r == -EAGAIN) {
      if (remaining_ms(clock_, deadline) == 0) {
        ++stats_.timeouts;
        return unexpected(node_error(Errc::timeout, 0, "no camera frame within the timeout"));
      }
      continue;
    }
    if (r < 0) {
      if (is_unplug(-r)) return unexpected(device_lost(-r));
      return unexpected(node_error(Errc::io, -r, "DQBUF failed"));
    }
    if (b.index >= buffer_count_ || buffers_[b.index].held) {
      ++stats_.errored;  // a buffer we never queued (old vb2 bug): ignore it
      continue;
    }
    count_sequence(b);

    const bool errored = (b.flags & V4L2_BUF_FLAG_ERROR) != 0;
    const bool short_buffer = b.bytesused < format_.size_image;
    if (errored || short_buffer) {
      errored ? ++stats_.errored : ++stats_.short_buffers;
      ++pending_dropped_;
      const Status q = queue(b.index);
      if (!q.ok()) {
        if (q.code() == Errc::no_device) return unexpected(device_lost(q.error().sys_errno));
        return unexpected(q.error());
      }
      continue;
    }
    return hold(b);
  }
}

Status V4l2Camera::reopen() {
  if (!reopen_.due(clock_.now_ns())) return node_error(Errc::no_device, 0, "camera unplugged");
  const Status s = open_device();
  if (s.code() == Errc::busy) return s;  // the consumer's move, not the camera's
  if (!s.ok()) {
    (void)reopen_.fail(clock_.now_ns());
    return node_error(Errc::no_device, s.error().sys_errno, "camera unplugged; reopen failed");
  }
  ++stats_.reopens;
  return Status();
}

void V4l2Camera::count_sequence(const v4l2_buffer& b) noexcept {
  // Sequence bookkeeping covers every dequeued buffer, good or not.
  std::uint32_t gap = 0;
  if (!have_sequence_) {
    have_sequence_ = true;
    first_sequence_ = b.sequence;  // some drivers do not restart at 0 on STREAMON
  } else {
    gap = b.sequence - last_sequence_ - 1;
    if (gap > 0x7FFFFFFFu) gap = 0;  // went backwards (driver reset): not a loss
  }
  last_sequence_ = b.sequence;
  stats_.dropped += gap;
  pending_dropped_ += gap;
}

CameraFrame V4l2Camera::hold(const v4l2_buffer& b) noexcept {
  Buffer& buf = buffers_[b.index];
  buf.held = true;
  CameraFrame f;
  f.data = {static_cast<const std::byte*>(buf.data), format_.size_image};
  f.format = format_;
  f.sequence = b.sequence - first_sequence_;
  f.slot = b.index;
  f.dropped_before = pending_dropped_;
  pending_dropped_ = 0;
  // A monotonic stamp is used only when it is a valid time (a driver bug must not
  // overflow the nanoseconds: tv_sec beyond ~292 years, tv_usec outside 0..999999).
  constexpr long long kMaxSec = 9'000'000'000LL;
  const bool valid_stamp = b.timestamp.tv_sec >= 0 && b.timestamp.tv_sec <= kMaxSec &&
                           b.timestamp.tv_usec >= 0 && b.timestamp.tv_usec < 1'000'000;
  if ((b.flags & V4L2_BUF_FLAG_TIMESTAMP_MASK) == V4L2_BUF_FLAG_TIMESTAMP_MONOTONIC && valid_stamp) {
    f.timestamp_ns = static_cast<MonoNs>(b.timestamp.tv_sec) * 1'000'000'000 +
                     static_cast<MonoNs>(b.timestamp.tv_usec) * 1'000;
  } else {
    f.timestamp_ns = clock_.now_ns();  // the driver's stamp is not monotonic (or not a time): ours is
  }
  ++stats_.frames;
  return f;
}

Status V4l2Camera::release(const CameraFrame& frame) {
  const void* p = frame.data.data();
  for (Buffer& o : orphans_) {
    if (o.data && o.data == p) {
      sys_.munmap(o.data, o.length);
      o = Buffer{};
      return Status();
    }
  }
  if (frame.slot >= buffer_count_ || buffers_[frame.slot].data != p || !buffers_[frame.slot].held) {
    return node_error(Errc::invalid_argument, 0, "frame is not held");
  }
  const Status s = queue(frame.slot);
  if (!s.ok()) {
    // The consumer has given the frame back whatever QBUF said: it must not be kept as
    // held, or a teardown would orphan a mapping nobody will ever release.
    buffers_[frame.slot].held = false;
    if (s.code() == Errc::no_device) return device_lost(s.error().sys_errno);
  }
  return s;
}

}  // namespace sqpose::hal
