// SPDX-License-Identifier: BSD-3-Clause
// Error values for sqpose: a small code set, an optional raw errno from the HAL, a static
// detail and a bounded context (which file, line, key or device), and Status / Result<T>
// modelled on pw::Status / pw::Result and spelled as a subset of std::expected (g++ 12
// has no std::expected under C++20), so a move to C++23 is mechanical. Nothing here
// allocates or throws: the context is a fixed array inside the Error.
#pragma once

#include <cstddef>
#include <cstdint>
#include <cstdlib>
#include <new>
#include <string_view>
#include <type_traits>
#include <utility>

#include "sqpose/core/capacity.hpp"

namespace sqpose {

/// What went wrong. Each code says what the caller can do about it.
enum class Errc : std::uint8_t {
  ok = 0,
  invalid_argument,   ///< The input is malformed or out of its documented domain.
  out_of_range,       ///< A value is outside the range the operation supports.
  capacity_exceeded,  ///< The input does not fit the configured capacity.
  too_few_points,     ///< Fewer usable points than the operation needs.
  degenerate,         ///< The input is geometrically degenerate (planar, collinear, ...).
  not_found,          ///< The named thing does not exist.
  busy,               ///< Temporarily unable; retry later.
  timeout,            ///< Nothing happened within the deadline.
  io,                 ///< An I/O operation failed (see sys_errno).
  no_device,          ///< The device is absent or was unplugged.
  unavailable,        ///< The service cannot be provided now.
  not_converged,      ///< An iterative method stopped before converging.
  numerical_failure,  ///< A factorisation or evaluation produced no usable number.
};

/// A static, human-readable name for the code. Never allocates.
constexpr const char* to_string(Errc c) noexcept {
  switch (c) {
    case Errc::ok: return "ok";
    case Errc::invalid_argument: return "invalid argument";
    case Errc::out_of_range: return "out of range";
    case Errc::capacity_exceeded: return "capacity exceeded";
    case Errc::too_few_points: return "too few points";
    case Errc::degenerate: return "degenerate input";
    case Errc::not_found: return "not found";
    case Errc::busy: return "busy";
    case Errc::timeout: return "timeout";
    case Errc::io: return "i/o error";
    case Errc::no_device: return "no device";
    case Errc::unavailable: return "unavailable";
    case Errc::not_converged: return "not converged";
    case Errc::numerical_failure: return "numerical failure";
  }
  return "unknown";
}

/// Text of at most N characters in a fixed array: never allocates; text beyond N is cut
/// and the string then ends in "..." (truncated() says so).
template <std::size_t N>
class FixedString {
  static_assert(N >= 8 && N < 65535, "a FixedString holds 8 to 65534 characters");

 public:
  constexpr FixedString() noexcept { data_[0] = '\0'; }
  constexpr FixedString(std::string_view s) noexcept { append(s); }  // NOLINT: like a string

  /// Appends s, cutting it (and marking the cut) when it does not fit.
  constexpr FixedString& append(std::string_view s) noexcept {
    if (truncated_) return *this;
    std::size_t n = s.size();
    if (size_ + n > N) {
      n = N - size_;
      truncated_ = true;
    }
    for (std::size_t i = 0; i < n; ++i) data_[size_ + i] = s[i];
    size_ = static_cast<std::uint16_t>(size_ + n);
    if (truncated_) {
      for (std::size_t i = N - 3; i < N; ++i) data_[i] = '.';
      size_ = static_cast<std::uint16_t>(N);
    }
    data_[size_] = '\0';
    return *this;
  }
  /// Appends a non-negative or negative integer in decimal.
  constexpr FixedString& append_int(long long v) noexcept {
    char digits[24];
    int n = 0;
    unsigned long long u = v < 0 ? 0ull - static_cast<unsigned long long>(v) : static_cast<unsigned long long>(v);
    do {
      digits[n++] = static_cast<char>('0' + u % 10);
      u /= 10;
    } while (u != 0);
    if (v < 0) digits[n++] = '-';
    char text[24];
    for (int i = 0; i < n; ++i) text[i] = digits[n - 1 - i];
    return append(std::string_view(text, static_cast<std::size_t>(n)));
  }

  constexpr const char* c_str() const noexcept { return data_; }
  constexpr std::string_view view() const noexcept { return {data_, size_}; }
  constexpr std::size_t size() const noexcept { return size_; }
  constexpr bool empty() const noexcept { return size_ == 0; }
  constexpr bool truncated() const noexcept { return truncated_; }
  static constexpr std::size_t capacity() noexcept { return N; }

 private:
  char data_[N + 1]{};
  std::uint16_t size_ = 0;
  bool truncated_ = false;
};

/// What an Error carries besides its static detail: the file and line, the key, the
/// device or the value it is about.
using ErrorContext = FixedString<capacity::kErrorContextChars>;

/// An error: the code, the errno the HAL saw (0 if none), a static detail string (a
/// string literal, never owned), e.g. "cloud has no finite point", and an optional
/// bounded context naming what it is about, e.g. "/etc/sqpose/sqposed.conf:12".
struct Error {
  Errc code = Errc::ok;
  std::int32_t sys_errno = 0;
  const char* detail = "";
  ErrorContext context{};

  /// This error with `where` as its context (replacing any context it had).
  constexpr Error with_context(std::string_view where) const noexcept {
    Error e = *this;
    e.context = ErrorContext(where);
    return e;
  }
};

/// The one-line message of an error: "context: detail", or whichever of the two is set
/// (the code's name when neither is). Bounded; never allocates.
using ErrorMessage = FixedString<capacity::kErrorContextChars + 96>;
constexpr ErrorMessage message(const Error& e) noexcept {
  ErrorMessage m;
  const std::string_view detail = e.detail ? std::string_view(e.detail) : std::string_view();
  if (!e.context.empty()) m.append(e.context.view());
  if (!e.context.empty() && !detail.empty()) m.append(": ");
  if (!detail.empty()) m.append(detail);
  if (m.empty()) m.append(to_string(e.code));
  return m;
}

/// For programmer bugs only (broken preconditions), never for bad input.
[[noreturn]] inline void panic(const char* file, int line, const char* msg) noexcept {
  (void)file;
  (void)line;
  (void)msg;
  std::abort();
}
#define SQPOSE_ASSERT(cond)                                          \
  do {                                                               \
    if (!(cond)) ::sqpose::panic(__FILE__, __LINE__, #cond);         \
  } while (0)

/// Tag type for constructing a Result in the error state, like std::unexpected.
template <typename E>
struct Unexpected {
  E error;
};
template <typename E>
Unexpected(E) -> Unexpected<E>;
inline Unexpected<Error> unexpected(Errc c, const char* detail = "") noexcept {
  return Unexpected<Error>{Error{c, 0, detail, {}}};
}
/// An error whose text is all context (e.g. a reader's "FILE:LINE: what is wrong").
inline Unexpected<Error> unexpected(Errc c, std::string_view context, const char* detail) noexcept {
  return Unexpected<Error>{Error{c, 0, detail, ErrorContext(context)}};
}
inline Unexpected<Error> unexpected(const Error& e) noexcept { return Unexpected<Error>{e}; }

/// Success or an Error.
class [[nodiscard]] Status {
 public:
  constexpr Status() noexcept = default;
  constexpr Status(Error e) noexcept : error_(e) {}  // NOLINT: implicit like expected
  constexpr Status(Errc c, const char* detail = "") noexcept : error_{c, 0, detail, {}} {}
  constexpr Status(Unexpected<Error> u) noexcept : error_(u.error) {}  // NOLINT
  static constexpr Status ok_status() noexcept { return Status(); }

  constexpr bool ok() const noexcept { return error_.code == Errc::ok; }
  constexpr explicit operator bool() const noexcept { return ok(); }
  constexpr Errc code() const noexcept { return error_.code; }
  constexpr const Error& error() const noexcept { return error_; }
  constexpr const char* detail() const noexcept { return error_.detail; }
  constexpr const ErrorContext& context() const noexcept { return error_.context; }
  /// "context: detail" (see message(const Error&)).
  constexpr ErrorMessage message() const noexcept { return ::sqpose::message(error_); }

 private:
  Error error_{};
};

/// A value or an error. The API is a subset of std::expected<T, E>. Accessing the value
/// of an error Result is a bug and panics (never undefined behaviour).
template <typename T, typename E = Error>
class [[nodiscard]] Result {
 public:
  Result(const T& v) : has_(true) { new (&storage_.value) T(v); }       // NOLINT
  Result(T&& v) : has_(true) { new (&storage_.value) T(std::move(v)); }  // NOLINT
  template <typename G>
  Result(Unexpected<G> u) : has_(false) {  // NOLINT
    new (&storage_.error) E(std::move(u.error));
  }
  Result(const Result& o) : has_(o.has_) { o.has_ ? construct_value(o.storage_.value) : construct_error(o.storage_.error); }
  Result(Result&& o) noexcept : has_(o.has_) {
    has_ ? construct_value(std::move(o.storage_.value)) : construct_error(std::move(o.storage_.error));
  }
  Result& operator=(Result o) noexcept {
    destroy();
    has_ = o.has_;
    has_ ? construct_value(std::move(o.storage_.value)) : construct_error(std::move(o.storage_.error));
    return *this;
  }
  ~Result() { destroy(); }

  bool has_value() const noexcept { return has_; }
  explicit operator bool() const noexcept { return has_; }
  T& value() & { SQPOSE_ASSERT(has_); return storage_.value; }
  const T& value() const& { SQPOSE_ASSERT(has_); return storage_.value; }
  T&& value() && { SQPOSE_ASSERT(has_); return std::move(storage_.value); }
  const E& error() const { SQPOSE_ASSERT(!has_); return storage_.error; }
  T& operator*() & { return value(); }
  const T& operator*() const& { return value(); }
  T* operator->() { return &value(); }
  const T* operator->() const { return &value(); }

 private:
  template <typename U> void construct_value(U&& v) { new (&storage_.value) T(std::forward<U>(v)); }
  template <typename U> void construct_error(U&& e) { new (&storage_.error) E(std::forward<U>(e)); }
  void destroy() noexcept {
    if (has_) storage_.value.~T(); else storage_.error.~E();
  }
  union Storage {
    Storage() {}
    ~Storage() {}
    T value;
    E error;
  } storage_;
  bool has_;
};

}  // namespace sqpose

/// Early-return a non-ok Status (PW_TRY).
#define SQPOSE_TRY(expr)                         \
  do {                                           \
    ::sqpose::Status sqpose_try_s_ = (expr);     \
    if (!sqpose_try_s_.ok()) return ::sqpose::unexpected(sqpose_try_s_.error()); \
  } while (0)
