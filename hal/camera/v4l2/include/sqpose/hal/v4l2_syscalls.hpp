// SPDX-License-Identifier: BSD-3-Clause
// The seam between V4l2Camera and the kernel: the five system calls it makes, behind an
// interface, so the camera's state machine is tested against a scripted fake driver
// (tests/hal/camera) on machines without /dev/video*. Every call returns what the system
// call returned, except that failures come back as -errno instead of -1 + errno.
#pragma once

#include <cstddef>
#include <cstdint>

#include "sqpose/hal/unique_fd.hpp"

namespace sqpose::hal {

class V4l2Syscalls : public FdCloser {
 public:
  virtual ~V4l2Syscalls() = default;
  /// \return a descriptor, or -errno.
  virtual int open(const char* path, int flags) = 0;
  int close(int fd) override = 0;
  /// \return >= 0, or -errno. Retrying on EINTR is the caller's business.
  virtual int ioctl(int fd, unsigned long request, void* arg) = 0;
  /// \return the mapping, or nullptr with *err = errno.
  virtual void* mmap(std::size_t length, int fd, std::int64_t offset, int* err) = 0;
  virtual int munmap(void* addr, std::size_t length) = 0;
  /// poll() on one descriptor. \return > 0 with *revents set, 0 on timeout, or -errno.
  virtual int poll(int fd, short events, int timeout_ms, short* revents) = 0;

  /// The real system calls.
  static V4l2Syscalls& system() noexcept;
};

}  // namespace sqpose::hal
