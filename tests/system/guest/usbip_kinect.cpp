// SPDX-License-Identifier: BSD-3-Clause
#include "usbip_kinect.hpp"

#include <arpa/inet.h>
#include <fcntl.h>
#include <poll.h>
#include <sys/socket.h>
#include <unistd.h>

#include <cerrno>
#include <cstdio>
#include <cstring>
#include <ctime>

namespace sqpose::systest {

namespace {

namespace kin = hal::kinect;

constexpr std::uint32_t kCmdSubmit = 1, kCmdUnlink = 2, kRetSubmit = 3, kRetUnlink = 4;
constexpr std::uint32_t kDirOut = 0, kDirIn = 1;
constexpr std::size_t kHeaderBytes = 48;
constexpr std::int32_t kEpipe = -32, kEconnreset = -104;
constexpr std::int64_t kMicroframeNs = 125'000;

std::uint32_t be32(const std::uint8_t* p) {
  std::uint32_t v;
  std::memcpy(&v, p, 4);
  return ntohl(v);
}
void put_be32(std::uint8_t* p, std::uint32_t v) {
  v = htonl(v);
  std::memcpy(p, &v, 4);
}
std::int64_t now_ns() {
  timespec ts{};
  clock_gettime(CLOCK_MONOTONIC, &ts);
  return std::int64_t{ts.tv_sec} * 1'000'000'000 + ts.tv_nsec;
}
bool read_all(int fd, void* b, std::size_t n) {
  std::size_t o = 0;
  while (o < n) {
    const ssize_t r = ::read(fd, static_cast<char*>(b) + o, n - o);
    if (r < 0 && errno == EINTR) continue;
    if (r <= 0) return false;
    o += static_cast<std::size_t>(r);
  }
  return true;
}
bool write_all(int fd, const void* b, std::size_t n) {
  std::size_t o = 0;
  while (o < n) {
    // MSG_NOSIGNAL: after a detach the kernel has closed its end (EPIPE, not SIGPIPE).
    const ssize_t r = ::send(fd, static_cast<const char*>(b) + o, n - o, MSG_NOSIGNAL);
    if (r < 0 && errno == EINTR) continue;
    if (r <= 0) return false;
    o += static_cast<std::size_t>(r);
  }
  return true;
}

// The camera of a Kinect for Xbox 360 (model 1414): device, configuration with interface 0
// and two iso IN endpoints (wMaxPacketSize 0x0BC0: 2 x 960 bytes per microframe).
constexpr std::uint8_t kDeviceDesc[18] = {18, 1, 0x00, 0x02, 0, 0, 0, 64, 0x5e, 0x04, 0xae, 0x02,
                                          0x0b, 0x01, 1, 2, 3, 1};
constexpr std::uint8_t kConfigDesc[32] = {9, 2, 32, 0, 1, 1, 0, 0x80, 0xfa,
                                          9, 4, 0, 0, 2, 0xff, 0xff, 0xff, 0,
                                          7, 5, 0x81, 1, 0xc0, 0x0b, 1,
                                          7, 5, 0x82, 1, 0xc0, 0x0b, 1};

}  // namespace

UsbipKinect::~UsbipKinect() {
  if (fd_ >= 0) ::close(fd_);
}

std::string UsbipKinect::attach() {
  if (frames_.empty()) return "no frames to stream";
  int sv[2];
  if (::socketpair(AF_UNIX, SOCK_STREAM | SOCK_CLOEXEC, 0, sv) < 0) return std::string("socketpair: ") + std::strerror(errno);
  const int a = ::open("/sys/devices/platform/vhci_hcd.0/attach", O_WRONLY | O_CLOEXEC);
  if (a < 0) {
    ::close(sv[0]);
    ::close(sv[1]);
    return std::string("open vhci_hcd.0/attach: ") + std::strerror(errno) + " (is vhci-hcd loaded?)";
  }
  char line[64];
  // devid = busnum << 16 | devnum of the (imaginary) exporting host; speed 3 = high.
  const int n = std::snprintf(line, sizeof line, "%d %d %u %d", options_.vhci_port, sv[1], (1u << 16) | 2u, 3);
  const ssize_t w = ::write(a, line, static_cast<std::size_t>(n));
  const int err = errno;
  ::close(a);
  ::close(sv[1]);  // the kernel holds its own reference
  if (w != n) {
    ::close(sv[0]);
    return std::string("write vhci attach: ") + std::strerror(err);
  }
  fd_ = sv[0];
  return "";
}

std::string UsbipKinect::detach() {
  const int a = ::open("/sys/devices/platform/vhci_hcd.0/detach", O_WRONLY | O_CLOEXEC);
  if (a < 0) return std::string("open vhci detach: ") + std::strerror(errno);
  char line[16];
  const int n = std::snprintf(line, sizeof line, "%d", options_.vhci_port);
  const ssize_t w = ::write(a, line, static_cast<std::size_t>(n));
  const int err = errno;
  ::close(a);
  return w == n ? "" : std::string("write vhci detach: ") + std::strerror(err);
}

UsbipKinect::Stats UsbipKinect::stats() const {
  std::lock_guard lock(mutex_);
  return stats_;
}

std::vector<hal::kinect::RegisterWrite> UsbipKinect::writes() const {
  std::lock_guard lock(mutex_);
  return writes_;
}

void UsbipKinect::serve() {
  std::uint8_t hdr[kHeaderBytes];
  while (!stop_.load()) {
    // Sleep until a command arrives or the first paced URB is due.
    std::int64_t wait_ns = 50'000'000;
    const std::int64_t now = now_ns();
    for (const Pending& p : pending_) {
      if (p.due_ns - now < wait_ns) wait_ns = p.due_ns - now;
    }
    if (wait_ns < 0) wait_ns = 0;
    pollfd pfd{fd_, POLLIN, 0};
    const timespec ts{static_cast<time_t>(wait_ns / 1'000'000'000), static_cast<long>(wait_ns % 1'000'000'000)};
    const int r = ::ppoll(&pfd, 1, &ts, nullptr);
    if (r < 0 && errno != EINTR) break;
    if (r > 0) {
      if (pfd.revents & (POLLHUP | POLLERR)) break;
      if (!read_all(fd_, hdr, sizeof hdr)) break;
      const std::uint32_t cmd = be32(hdr);
      if (cmd == kCmdSubmit) {
        if (!handle_submit(hdr)) break;
      } else if (cmd == kCmdUnlink) {
        const std::uint32_t seq = be32(hdr + 4), victim = be32(hdr + 20);
        std::int32_t status = 0;  // already completed
        for (auto it = pending_.begin(); it != pending_.end(); ++it) {
          if (it->seq == victim) {
            pending_.erase(it);
            status = kEconnreset;
            break;
          }
        }
        for (auto it = held_.begin(); it != held_.end(); ++it) {
          if (*it == victim) {
            held_.erase(it);
            status = kEconnreset;
            break;
          }
        }
        {
          std::lock_guard lock(mutex_);
          ++stats_.unlinks;
        }
        std::uint8_t ret[kHeaderBytes] = {};
        put_be32(ret, kRetUnlink);
        put_be32(ret + 4, seq);
        put_be32(ret + 20, static_cast<std::uint32_t>(status));
        if (!write_all(fd_, ret, sizeof ret)) break;
      } else {
        std::fprintf(stderr, "usbip-kinect: unknown USB/IP command %u\n", cmd);
        break;
      }
    }
    // Complete every paced URB that is due, in submission order.
    const std::int64_t t = now_ns();
    bool ok = true;
    while (ok && !pending_.empty() && pending_.front().due_ns <= t) {
      Pending p = std::move(pending_.front());
      pending_.erase(pending_.begin());
      ok = complete_iso(p);
    }
    if (!ok) break;
  }
  if (fd_ >= 0) {
    ::close(fd_);
    fd_ = -1;
  }
}

bool UsbipKinect::handle_submit(const std::uint8_t* hdr) {
  const std::uint32_t seq = be32(hdr + 4), dir = be32(hdr + 12), ep = be32(hdr + 16);
  const std::int32_t length = static_cast<std::int32_t>(be32(hdr + 24));
  const std::int32_t start_frame = static_cast<std::int32_t>(be32(hdr + 28));
  const std::int32_t packets = static_cast<std::int32_t>(be32(hdr + 32));
  if (length < 0 || length > (1 << 20) || packets < 0 || packets > 1024) return false;
  std::vector<std::uint8_t> out_data;
  if (dir == kDirOut && length > 0) {
    out_data.resize(static_cast<std::size_t>(length));
    if (!read_all(fd_, out_data.data(), out_data.size())) return false;
  }
  std::vector<std::uint32_t> iso(static_cast<std::size_t>(packets) * 4);
  if (packets > 0) {
    if (!read_all(fd_, iso.data(), iso.size() * 4)) return false;
    for (std::uint32_t& v : iso) v = ntohl(v);
  }
  if (ep == 0) return handle_control(seq, dir, hdr + 40, out_data, length);
  if (ep == (kin::kEndpointDepth & 0x0f) && dir == kDirIn && packets > 0) {
    const std::int64_t now = now_ns();
    std::int64_t due = now;
    if (options_.pace) {
      due = (next_due_ns_ > now ? next_due_ns_ : now) + packets * kMicroframeNs;
      next_due_ns_ = due;
    }
    pending_.push_back({seq, length, packets, start_frame, std::move(iso), due});
    return true;
  }
  // Video (0x81) and anything else: never completes (unlinked at teardown).
  pending_.push_back({seq, length, packets, start_frame, std::move(iso), INT64_MAX});
  return true;
}

bool UsbipKinect::send_ret(std::uint32_t seq, std::int32_t status, const std::uint8_t* data, std::int32_t actual,
                           std::int32_t packets, std::int32_t start_frame, const std::vector<std::uint32_t>* iso) {
  std::uint8_t ret[kHeaderBytes] = {};
  put_be32(ret, kRetSubmit);
  put_be32(ret + 4, seq);
  put_be32(ret + 20, static_cast<std::uint32_t>(status));
  put_be32(ret + 24, static_cast<std::uint32_t>(actual));
  put_be32(ret + 28, static_cast<std::uint32_t>(start_frame));
  put_be32(ret + 32, static_cast<std::uint32_t>(packets));
  if (!write_all(fd_, ret, sizeof ret)) return false;
  if (data && actual > 0 && !write_all(fd_, data, static_cast<std::size_t>(actual))) return false;
  if (iso && packets > 0) {
    std::vector<std::uint32_t> be(iso->size());
    for (std::size_t i = 0; i < be.size(); ++i) be[i] = htonl((*iso)[i]);
    if (!write_all(fd_, be.data(), be.size() * 4)) return false;
  }
  return true;
}

bool UsbipKinect::handle_control(std::uint32_t seq, std::uint32_t dir, const std::uint8_t* s,
                                 const std::vector<std::uint8_t>& out_data, std::int32_t length) {
  {
    std::lock_guard lock(mutex_);
    ++stats_.control;
  }
  const std::uint8_t type = s[0], req = s[1];
  const std::uint16_t value = static_cast<std::uint16_t>(s[2] | (s[3] << 8));
  const std::uint16_t wlength = static_cast<std::uint16_t>(s[6] | (s[7] << 8));
  std::vector<std::uint8_t> in;
  std::int32_t status = 0;
  if (type == 0x80 && req == 6) {  // GET_DESCRIPTOR
    const int kind = value >> 8, index = value & 0xff;
    if (kind == 1) {
      in.assign(kDeviceDesc, kDeviceDesc + sizeof kDeviceDesc);
    } else if (kind == 2) {
      in.assign(kConfigDesc, kConfigDesc + sizeof kConfigDesc);
    } else if (kind == 3 && index == 0) {
      in = {4, 3, 0x09, 0x04};
    } else if (kind == 3 && index <= 3) {
      const std::string text = index == 1 ? "Microsoft" : index == 2 ? "Xbox NUI Camera" : options_.serial;
      in = {0, 3};
      for (char c : text) {
        in.push_back(static_cast<std::uint8_t>(c));
        in.push_back(0);
      }
      in[0] = static_cast<std::uint8_t>(in.size());
    } else {
      status = kEpipe;  // qualifier, BOS, other speed: stall, as a 2.0 device may
    }
  } else if (type == 0x80 && req == 0) {  // GET_STATUS (device): self-powered
    in = {1, 0};
  } else if ((type == 0x81 || type == 0x82) && req == 0) {
    in = {0, 0};
  } else if (type == 0x80 && req == 8) {  // GET_CONFIGURATION
    in = {1};
  } else if (type == 0x81 && req == 10) {  // GET_INTERFACE
    in = {0};
  } else if ((type & 0x80) == 0 && (type & 0x60) == 0) {
    // Standard OUT requests without data: SET_CONFIGURATION, SET_INTERFACE,
    // CLEAR_FEATURE (halt), SET_FEATURE: accepted.
  } else if (type == kin::kCmdRequestType && req == 0) {  // a GM command
    if (out_data.size() >= 6) {
      std::lock_guard lock(mutex_);
      unsigned& left = miss_left_[out_data[4]];  // the opcode's low byte
      if (left > 0) {
        --left;
        held_.push_back(seq);  // missed: no answer until the host gives up and unlinks it
        ++stats_.commands_missed;
        return true;
      }
    }
    gm(out_data.data(), out_data.size());
    return send_ret(seq, 0, nullptr, length, 0, 0, nullptr);
  } else if (type == kin::kReplyRequestType && req == 0) {  // its RB reply (once)
    in.swap(reply_);
  } else {
    status = kEpipe;
  }
  if (dir == kDirIn) {
    if (in.size() > wlength) in.resize(wlength);
    return send_ret(seq, status, in.data(), status ? 0 : static_cast<std::int32_t>(in.size()), 0, 0, nullptr);
  }
  return send_ret(seq, status, nullptr, status ? 0 : length, 0, 0, nullptr);
}

void UsbipKinect::gm(const std::uint8_t* d, std::size_t n) {
  if (n < 8 || d[0] != 'G' || d[1] != 'M') return;
  const std::uint16_t cmd = static_cast<std::uint16_t>(d[4] | (d[5] << 8));
  const std::uint16_t tag = static_cast<std::uint16_t>(d[6] | (d[7] << 8));
  std::vector<std::uint8_t> payload;
  if (cmd == static_cast<std::uint16_t>(kin::Opcode::write_register) && n >= 12) {
    std::lock_guard lock(mutex_);
    writes_.push_back({static_cast<std::uint16_t>(d[8] | (d[9] << 8)), static_cast<std::uint16_t>(d[10] | (d[11] << 8))});
    payload = {0, 0};
  } else if (cmd == static_cast<std::uint16_t>(kin::Opcode::fixed_params)) {
    payload.assign(322, 0);
    const kin::ZeroPlane& z = options_.zero_plane;
    const float zp[] = {z.dcmos_emitter_distance, z.dcmos_rcmos_distance, z.reference_distance, z.reference_pixel_size};
    std::memcpy(&payload[kin::kFixedParamsZeroPlaneOffset], zp, sizeof zp);
  } else if (cmd == static_cast<std::uint16_t>(kin::Opcode::algorithm_params)) {
    payload = {static_cast<std::uint8_t>(options_.zero_plane.const_shift),
               static_cast<std::uint8_t>(options_.zero_plane.const_shift >> 8), 0, 0};
  } else {
    return;  // unknown: no reply, the host times out
  }
  reply_ = {'R', 'B', static_cast<std::uint8_t>(payload.size() / 2), 0, static_cast<std::uint8_t>(cmd),
            static_cast<std::uint8_t>(cmd >> 8), static_cast<std::uint8_t>(tag), static_cast<std::uint8_t>(tag >> 8)};
  reply_.insert(reply_.end(), payload.begin(), payload.end());
}

void UsbipKinect::refill() {
  const std::uint64_t k = frame_k_.load();
  const std::vector<std::uint16_t>& pixels = frames_[k % frames_.size()];
  std::vector<std::uint8_t> packed(kin::kDepthPackedBytes);
  kin::pack_11bit(pixels, packed);
  const std::uint32_t every = loss_every_.load(), drop = loss_index_.load();
  const bool lossy = every != 0 && k % every == every - 1;
  stream_.clear();
  stream_pos_ = 0;
  for (std::uint32_t i = 0; i < kin::kDepthPacketsPerFrame; ++i) {
    const std::size_t n = i + 1 == kin::kDepthPacketsPerFrame ? kin::kDepthLastPayloadBytes : kin::kDepthPayloadBytes;
    std::vector<std::uint8_t> p(kin::kPacketHeaderBytes + n);
    kin::PacketHeader h;
    h.flag = static_cast<std::uint8_t>(kin::kStreamDepth + (i == 0                                 ? kin::kStartOfFrame
                                                           : i + 1 == kin::kDepthPacketsPerFrame ? kin::kEndOfFrame
                                                                                                 : kin::kMiddleOfFrame));
    h.sequence = seq_++;
    h.timestamp = static_cast<std::uint32_t>(1000 + k * kin::kDepthFramePeriodTicks);
    kin::write_packet_header(h, p);
    std::memcpy(p.data() + kin::kPacketHeaderBytes, packed.data() + std::size_t{i} * kin::kDepthPayloadBytes, n);
    if (lossy && i == drop) {
      std::lock_guard lock(mutex_);
      ++stats_.packets_dropped;
      continue;  // lost on the way: a sequence gap
    }
    stream_.push_back(std::move(p));
  }
  frame_k_ = k + 1;
  std::lock_guard lock(mutex_);
  ++stats_.frames;
}

bool UsbipKinect::complete_iso(Pending& p) {
  std::vector<std::uint8_t> data;
  data.reserve(static_cast<std::size_t>(p.packets) * 1760);
  std::uint64_t sent = 0;
  for (std::int32_t i = 0; i < p.packets; ++i) {
    std::uint32_t* d = &p.iso[static_cast<std::size_t>(i) * 4];  // offset, length, actual, status
    d[2] = 0;
    d[3] = 0;
    ++frame_slot_;
    if (slot_++ % 8 == 7) continue;  // an idle microframe: zero-length packet
    if (stream_pos_ >= stream_.size()) {
      if (frame_slot_ < options_.frame_slots) continue;  // idle until the next frame is due
      refill();
      frame_slot_ = 1;
    }
    const std::vector<std::uint8_t>& pkt = stream_[stream_pos_++];
    const std::size_t n = pkt.size() < d[1] ? pkt.size() : d[1];
    data.insert(data.end(), pkt.begin(), pkt.begin() + static_cast<std::ptrdiff_t>(n));
    d[2] = static_cast<std::uint32_t>(n);
    ++sent;
  }
  {
    std::lock_guard lock(mutex_);
    ++stats_.iso_urbs;
    stats_.packets += sent;
  }
  return send_ret(p.seq, 0, data.data(), static_cast<std::int32_t>(data.size()), p.packets, p.start_frame, &p.iso);
}

}  // namespace sqpose::systest
