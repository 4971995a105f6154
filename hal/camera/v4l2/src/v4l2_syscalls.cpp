// SPDX-License-Identifier: BSD-3-Clause
#include "sqpose/hal/v4l2_syscalls.hpp"

#include <fcntl.h>
#include <poll.h>
#include <sys/ioctl.h>
#include <sys/mman.h>
#include <unistd.h>

#include <cerrno>

namespace sqpose::hal {

namespace {
class SystemCalls final : public V4l2Syscalls {
 public:
  int open(const char* path, int flags) override {
    const int fd = ::open(path, flags);
    return fd < 0 ? -errno : fd;
  }
  int close(int fd) override { return ::close(fd) < 0 ? -errno : 0; }
  int ioctl(int fd, unsigned long request, void* arg) override {
    const int r = ::ioctl(fd, request, arg);
    return r < 0 ? -errno : r;
  }
  void* mmap(std::size_t length, int fd, std::int64_t offset, int* err) override {
    void* p = ::mmap(nullptr, length, PROT_READ | PROT_WRITE, MAP_SHARED, fd, static_cast<off_t>(offset));
    if (p == MAP_FAILED) {
      *err = errno;
      return nullptr;
    }
    return p;
  }
  int munmap(void* addr, std::size_t length) override {
    return ::munmap(addr, length) < 0 ? -errno : 0;
  }
  int poll(int fd, short events, int timeout_ms, short* revents) override {
    pollfd p{fd, events, 0};
    const int r = ::poll(&p, 1, timeout_ms);
    if (r < 0) return -errno;
    *revents = p.revents;
    return r;
  }
};
}  // namespace

V4l2Syscalls& V4l2Syscalls::system() noexcept {
  static SystemCalls calls;
  return calls;
}

}  // namespace sqpose::hal
