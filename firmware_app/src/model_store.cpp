// SPDX-License-Identifier: BSD-3-Clause
#include "sqpose/app/model_store.hpp"

#include <fcntl.h>
#include <unistd.h>

#include <algorithm>
#include <cerrno>
#include <cmath>
#include <cstdio>
#include <cstring>
#include <fstream>
#include <sstream>

namespace sqpose::app {
namespace {

std::uint32_t fnv1a(const char* p, std::size_t n) noexcept {
  std::uint32_t h = 2166136261u;
  for (std::size_t i = 0; i < n; ++i) {
    h ^= static_cast<unsigned char>(p[i]);
    h *= 16777619u;
  }
  return h;
}

constexpr const char* kHeader = "sqpose-models 1\n";

/// What a model of a graspable object can be: finite semi-axes in [kMinSemiAxis,
/// kMaxSemiAxis] metres and exponents in [kMinExponent, kMaxExponent]. Anything else in a
/// file (one whose checksum was recomputed after an edit) is refused, and store() never
/// formats it. The lower bounds sit above the file's resolution (semi-axes written to
/// 1 um, exponents to 1e-4), so every model store() writes loads back: a 1e-90 m
/// semi-axis, once accepted, was written as 0 and the file then refused (found by the
/// model_store fuzz target).
constexpr double kMinSemiAxis = 1e-5;
constexpr double kMaxSemiAxis = 10.0;
constexpr double kMinExponent = 1e-3;
constexpr double kMaxExponent = 10.0;
bool plausible(const Model& m) noexcept {
  for (int k = 0; k < 3; ++k) {
    if (!(m.semi_axes[k] >= kMinSemiAxis && m.semi_axes[k] <= kMaxSemiAxis)) return false;
  }
  return m.e1 >= kMinExponent && m.e1 <= kMaxExponent && m.e2 >= kMinExponent && m.e2 <= kMaxExponent;
}

}  // namespace

Vec3d sorted_axes(const Vec3d& a) noexcept {
  Vec3d s = a;
  std::sort(s.data(), s.data() + 3);
  return s;
}

bool matches(const Model& m, const Vec3d& semi_axes, double rel) noexcept {
  if (!m.used) return false;
  const Vec3d s = sorted_axes(semi_axes);
  for (int k = 0; k < 3; ++k) {
    if (!(std::abs(s[k] - m.semi_axes[k]) <= rel * m.semi_axes[k])) return false;
  }
  return true;
}

ModelStore::ModelStore(std::string path, int slots)
    : path_(std::move(path)), tmp_path_(path_ + ".tmp"), slots_(std::clamp(slots, 1, kMaxSlots)) {
  const auto slash = path_.rfind('/');
  dir_ = slash == std::string::npos ? "." : (slash == 0 ? "/" : path_.substr(0, slash));
}

const Model& ModelStore::slot(int k) const noexcept {
  static const Model kNone{};
  if (k < 1 || k > slots_) return kNone;
  return models_[static_cast<std::size_t>(k)];
}

Status ModelStore::load() {
  models_ = {};
  std::ifstream in(path_, std::ios::binary);
  if (!in) {
    if (errno == ENOENT) return {};
    const int e = errno;
    return Error{Errc::io, e, "", ErrorContext(path_ + ": " + std::strerror(e))};
  }
  std::stringstream ss;
  ss << in.rdbuf();
  const std::string text = ss.str();
  const auto end = text.rfind("end ");
  unsigned sum = 0;
  if (text.rfind(kHeader, 0) != 0 || end == std::string::npos ||
      std::sscanf(text.c_str() + end, "end %8x\n", &sum) != 1 ||
      fnv1a(text.data(), end) != sum) {
    return unexpected(Errc::invalid_argument,
                      path_ + ": not a complete sqpose model file (header or checksum wrong): ignored", "");
  }
  std::array<Model, kMaxSlots + 1> m{};
  std::istringstream lines(text.substr(std::strlen(kHeader), end - std::strlen(kHeader)));
  std::string line;
  while (std::getline(lines, line)) {
    int k = 0;
    Model x;
    if (std::sscanf(line.c_str(), "slot %d a %lf %lf %lf e %lf %lf", &k, &x.semi_axes[0], &x.semi_axes[1],
                    &x.semi_axes[2], &x.e1, &x.e2) != 6 || k < 1 || k > kMaxSlots || !plausible(x)) {
      return unexpected(Errc::invalid_argument, path_ + ": malformed line '" + line + "'", "");
    }
    x.used = true;
    m[static_cast<std::size_t>(k)] = x;
  }
  models_ = m;
  return {};
}

Status ModelStore::store(int k, const Model& model) noexcept {
  if (k < 1 || k > slots_) return Status(Errc::out_of_range, "no such model slot");
  if (!plausible(model)) return Status(Errc::invalid_argument, "implausible model (semi-axes or exponents)");
  std::array<Model, kMaxSlots + 1> next = models_;
  next[static_cast<std::size_t>(k)] = model;
  next[static_cast<std::size_t>(k)].used = true;
  next[static_cast<std::size_t>(k)].semi_axes = sorted_axes(model.semi_axes);

  // Plausible models print in under 60 bytes a line (15 lines fit); each write is still
  // bounded, so the buffer can never be overrun.
  char buf[2048];
  std::size_t n = 0;
  auto append = [&](int w) {
    if (w < 0 || static_cast<std::size_t>(w) >= sizeof buf - n) return false;
    n += static_cast<std::size_t>(w);
    return true;
  };
  bool fits = append(std::snprintf(buf, sizeof buf, "%s", kHeader));
  for (int s = 1; s <= kMaxSlots && fits; ++s) {
    const Model& x = next[static_cast<std::size_t>(s)];
    if (!x.used) continue;
    fits = append(std::snprintf(buf + n, sizeof buf - n, "slot %d a %.6f %.6f %.6f e %.4f %.4f\n", s,
                                x.semi_axes[0], x.semi_axes[1], x.semi_axes[2], x.e1, x.e2));
  }
  const std::uint32_t sum = fnv1a(buf, n);
  if (fits) fits = append(std::snprintf(buf + n, sizeof buf - n, "end %08x\n", sum));
  if (!fits) return Status(Errc::capacity_exceeded, "model file larger than its buffer");

  const int fd = ::open(tmp_path_.c_str(), O_WRONLY | O_CREAT | O_TRUNC | O_CLOEXEC, 0644);
  if (fd < 0) return Error{Errc::io, errno, "cannot create the temporary model file"};
  std::size_t limit = n;
  const bool cut = cut_after_ >= 0;
  if (cut) limit = std::min(n, static_cast<std::size_t>(cut_after_));
  cut_after_ = -1;
  std::size_t done = 0;
  while (done < limit) {
    const ssize_t w = ::write(fd, buf + done, limit - done);
    if (w < 0) {
      if (errno == EINTR) continue;
      const int e = errno;
      ::close(fd);
      ::unlink(tmp_path_.c_str());
      return Error{Errc::io, e, "cannot write the temporary model file"};
    }
    done += static_cast<std::size_t>(w);
  }
  if (cut) {  // the power went: the process is gone, nothing else happens
    ::close(fd);
    return Error{Errc::io, 0, "simulated power cut while writing the model file"};
  }
  if (::fsync(fd) != 0) {
    const int e = errno;
    ::close(fd);
    ::unlink(tmp_path_.c_str());
    return Error{Errc::io, e, "cannot fsync the temporary model file"};
  }
  ::close(fd);
  if (::rename(tmp_path_.c_str(), path_.c_str()) != 0) {
    const int e = errno;
    ::unlink(tmp_path_.c_str());
    return Error{Errc::io, e, "cannot rename the model file into place"};
  }
  const int dfd = ::open(dir_.c_str(), O_RDONLY | O_DIRECTORY | O_CLOEXEC);
  if (dfd >= 0) {  // make the rename itself durable
    ::fsync(dfd);
    ::close(dfd);
  }
  models_ = next;
  return {};
}

}  // namespace sqpose::app
