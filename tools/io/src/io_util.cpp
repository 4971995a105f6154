// SPDX-License-Identifier: BSD-3-Clause
// File access and text helpers for the readers and writers (see io_util.hpp). POSIX calls
// are used for reading (fstat size check) and for the atomic mkstemp + rename write.
#include "io_util.hpp"

#include <fcntl.h>
#include <sys/stat.h>
#include <unistd.h>

#include <algorithm>
#include <cerrno>
#include <charconv>
#include <type_traits>
#include <cstdlib>
#include <cmath>
#include <filesystem>
#include <limits>
#include <system_error>

namespace sqpose::io::detail {
namespace {

std::string errno_text(int err) { return std::generic_category().message(err); }

// Closes a file descriptor on scope exit.
struct FdGuard {
  int fd = -1;
  ~FdGuard() {
    if (fd >= 0) ::close(fd);
  }
};

Status open_regular(const std::string& path, FdGuard& guard, std::uint64_t& size) {
  guard.fd = ::open(path.c_str(), O_RDONLY | O_CLOEXEC);
  if (guard.fd < 0) {
    const int err = errno;
    return error_text(err == ENOENT ? Errc::not_found : Errc::io, "cannot open file: " + errno_text(err), err);
  }
  struct stat st {};
  if (::fstat(guard.fd, &st) != 0) {
    const int err = errno;
    return error_text(Errc::io, "cannot stat file: " + errno_text(err), err);
  }
  if (!S_ISREG(st.st_mode)) return invalid("not a regular file");
  size = static_cast<std::uint64_t>(st.st_size);
  return {};
}

// Reads up to out.size() bytes; shrinks `out` to what was read.
Status read_fd(int fd, std::string& out) {
  std::size_t got = 0;
  while (got < out.size()) {
    const ssize_t r = ::read(fd, out.data() + got, out.size() - got);
    if (r < 0) {
      if (errno == EINTR) continue;
      const int err = errno;
      return error_text(Errc::io, "read error: " + errno_text(err), err);
    }
    if (r == 0) break;  // the file shrank while we read it
    got += static_cast<std::size_t>(r);
  }
  out.resize(got);
  return {};
}

bool is_space(char c) { return c == ' ' || c == '\t' || c == '\r' || c == '\v' || c == '\f'; }

}  // namespace

Status read_file(const std::string& path, std::string& out) {
  FdGuard guard;
  std::uint64_t size = 0;
  SQPOSE_TRY(open_regular(path, guard, size));
  if (size > kMaxFileBytes) {
    return too_large("file too large (" + std::to_string(size) + " bytes, limit " +
                     std::to_string(kMaxFileBytes) + ")");
  }
  out.assign(static_cast<std::size_t>(size), '\0');
  return read_fd(guard.fd, out);
}

Status write_file_atomic(const std::string& path, std::string_view bytes) {
  namespace fs = std::filesystem;
  const fs::path target(path);
  if (!target.has_filename()) return invalid("not a file path");
  const fs::path dir = target.has_parent_path() ? target.parent_path() : fs::path(".");
  std::string name = ".";  // appended, not "." + ...: g++ 12 warns falsely (-Wrestrict) on that
  name += target.filename().string();
  name += ".tmp.XXXXXX";
  std::string tmpl = (dir / name).string();

  const int fd = ::mkstemp(tmpl.data());
  if (fd < 0) {
    const int err = errno;
    return error_text(Errc::io, "cannot create a temporary file in '" + dir.string() + "': " + errno_text(err), err);
  }
  auto abandon = [&](const std::string& what, int err) {
    ::close(fd);
    ::unlink(tmpl.c_str());
    return Status(error_text(Errc::io, what + ": " + errno_text(err), err));
  };
  std::size_t done = 0;
  while (done < bytes.size()) {
    const ssize_t w = ::write(fd, bytes.data() + done, bytes.size() - done);
    if (w < 0) {
      if (errno == EINTR) continue;
      return abandon("write error", errno);
    }
    done += static_cast<std::size_t>(w);
  }
  if (::fchmod(fd, 0644) != 0) return abandon("cannot set permissions", errno);
  if (::fsync(fd) != 0) return abandon("fsync failed", errno);
  if (::close(fd) != 0) {
    const int err = errno;
    ::unlink(tmpl.c_str());
    return error_text(Errc::io, "close failed: " + errno_text(err), err);
  }
  if (::rename(tmpl.c_str(), path.c_str()) != 0) {
    const int err = errno;
    ::unlink(tmpl.c_str());
    return error_text(Errc::io, "cannot rename the temporary file into place: " + errno_text(err), err);
  }
  return {};
}

Error about_file(const std::string& path, const Error& e) {
  const std::string_view what = e.context.view();
  const std::size_t capacity = ErrorContext::capacity();
  const std::size_t room = what.size() + 2 < capacity ? capacity - what.size() - 2 : 0;
  const std::size_t keep = std::max(room, kMinPathChars);  // the path's share of the text
  std::string text;
  if (path.size() > keep) {
    const std::size_t tail = (keep - 3) * 2 / 3, head = keep - 3 - tail;
    text.append(path, 0, head).append("...").append(path, path.size() - tail, tail);
  } else {
    text = path;
  }
  text.append(": ").append(what);
  Error out = e;
  out.context = ErrorContext(text);
  return out;
}

std::string quote(std::string_view token) {
  constexpr std::size_t kMax = 40;
  std::string q = "'";
  for (std::size_t i = 0; i < token.size() && i < kMax; ++i) {
    const auto c = static_cast<unsigned char>(token[i]);
    q += (c >= 0x20 && c < 0x7f) ? static_cast<char>(c) : '?';
  }
  if (token.size() > kMax) q += "...";
  q += "'";
  return q;
}

bool LineCursor::next(std::string_view& line) {
  if (pos_ >= text_.size()) return false;
  const std::size_t nl = text_.find('\n', pos_);
  const std::size_t end = nl == std::string_view::npos ? text_.size() : nl;
  line = text_.substr(pos_, end - pos_);
  if (!line.empty() && line.back() == '\r') line.remove_suffix(1);
  pos_ = nl == std::string_view::npos ? text_.size() : nl + 1;
  ++line_number_;
  return true;
}

void split_ws(std::string_view line, std::vector<std::string_view>& out) {
  out.clear();
  std::size_t i = 0;
  while (i < line.size()) {
    while (i < line.size() && is_space(line[i])) ++i;
    const std::size_t start = i;
    while (i < line.size() && !is_space(line[i])) ++i;
    if (i > start) out.push_back(line.substr(start, i - start));
  }
}

float narrow_to_float(double v) {
  constexpr double kMax = std::numeric_limits<float>::max();
  if (v > kMax) return std::numeric_limits<float>::infinity();
  if (v < -kMax) return -std::numeric_limits<float>::infinity();
  return static_cast<float>(v);  // NaN and in-range values convert exactly or by rounding
}

namespace {

// Strict: the whole token must be a number. Overflow and underflow keep strtod's correctly
// signed inf or 0 (or denormal) instead of failing.
template <typename T>
bool parse_real(std::string_view token, T& out) {
  if (!token.empty() && token.front() == '+') token.remove_prefix(1);
  if (token.empty() || token.front() == '+') return false;
  const char* const last = token.data() + token.size();
  const auto [ptr, ec] = std::from_chars(token.data(), last, out);
  if (ptr != last) return false;
  if (ec == std::errc::result_out_of_range) {
    const std::string copy(token);
    if constexpr (std::is_same_v<T, float>)
      out = std::strtof(copy.c_str(), nullptr);
    else
      out = std::strtod(copy.c_str(), nullptr);
    return true;
  }
  return ec == std::errc{};
}

}  // namespace

bool parse_double(std::string_view token, double& out) { return parse_real(token, out); }
bool parse_float(std::string_view token, float& out) { return parse_real(token, out); }

bool parse_u64(std::string_view token, std::uint64_t& out) {
  if (!token.empty() && token.front() == '+') token.remove_prefix(1);
  if (token.empty() || token.front() == '-' || token.front() == '+') return false;
  const char* const last = token.data() + token.size();
  const auto [ptr, ec] = std::from_chars(token.data(), last, out);
  return ec == std::errc{} && ptr == last;
}

bool parse_i64(std::string_view token, std::int64_t& out) {
  if (!token.empty() && token.front() == '+') token.remove_prefix(1);
  if (token.empty() || token.front() == '+') return false;
  const char* const last = token.data() + token.size();
  const auto [ptr, ec] = std::from_chars(token.data(), last, out);
  return ec == std::errc{} && ptr == last;
}

void append_number(std::string& out, float v) {
  if (std::isnan(v)) {
    out += "nan";
    return;
  }
  char buf[32];
  const auto [ptr, ec] = std::to_chars(buf, buf + sizeof buf, v);
  (void)ec;  // 32 bytes always suffice for the shortest float representation
  out.append(buf, ptr);
}

}  // namespace sqpose::io::detail
