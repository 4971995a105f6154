// SPDX-License-Identifier: BSD-3-Clause
// A move-only owner of a file descriptor (after libcamera's UniqueFD). -1 means none.
// It closes with ::close, or through an FdCloser when the descriptor came from a seam
// that must close it too (V4l2Syscalls: a test's fake driver hands out numbers that are
// not the process's descriptors).
#pragma once

#include <utility>

namespace sqpose::hal {

/// Whatever closes the descriptors it hands out. \return 0, or -errno.
class FdCloser {
 public:
  virtual int close(int fd) = 0;

 protected:
  ~FdCloser() = default;
};

class UniqueFd {
 public:
  UniqueFd() noexcept = default;
  explicit UniqueFd(int fd) noexcept : fd_(fd) {}
  /// Owns `fd`, which `closer` closes (it must outlive this owner).
  UniqueFd(int fd, FdCloser& closer) noexcept : fd_(fd), closer_(&closer) {}
  UniqueFd(UniqueFd&& o) noexcept
      : fd_(std::exchange(o.fd_, -1)), closer_(std::exchange(o.closer_, nullptr)) {}
  UniqueFd& operator=(UniqueFd&& o) noexcept {
    if (this != &o) {
      reset();
      fd_ = std::exchange(o.fd_, -1);
      closer_ = std::exchange(o.closer_, nullptr);
    }
    return *this;
  }
  UniqueFd(const UniqueFd&) = delete;
  UniqueFd& operator=(const UniqueFd&) = delete;
  ~UniqueFd() { reset(); }

  int get() const noexcept { return fd_; }
  bool valid() const noexcept { return fd_ >= 0; }
  [[nodiscard]] int release() noexcept { return std::exchange(fd_, -1); }
  /// Closes the current descriptor (if any) and takes `fd` (closed the same way).
  void reset(int fd = -1) noexcept;

 private:
  int fd_ = -1;
  FdCloser* closer_ = nullptr;  // nullptr: ::close
};

}  // namespace sqpose::hal
