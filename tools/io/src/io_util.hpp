// SPDX-License-Identifier: BSD-3-Clause
// Internal helpers shared by the PCD and PLY code: whole-file reading with size limits,
// atomic writing, a line cursor, whitespace splitting and strict number parsing. Every
// function here works on bounded views and reports failure by value, never by throwing.
// An error's text lives in its context (Error::context, detail ""): first what is wrong,
// then fail() puts the file's path in front ("<path>: <what is wrong>").
#pragma once

#include <bit>
#include <cstdint>
#include <cstring>
#include <string>
#include <string_view>
#include <vector>

#include "sqpose/core/status.hpp"
#include "sqpose/io/cloud_io.hpp"

namespace sqpose::io::detail {

static_assert(std::endian::native == std::endian::little,
              "the binary readers assume a little-endian host");

/// Files larger than this are refused before reading.
inline constexpr std::uint64_t kMaxFileBytes = std::uint64_t{4} << 30;
/// Decoded binary payloads (e.g. a binary_compressed block) larger than this are refused.
inline constexpr std::uint64_t kMaxPayloadBytes = std::uint64_t{1} << 30;

/// Reads a whole regular file into `out`. On failure the error's text says what went
/// wrong, without the path (Errc::not_found, io, invalid_argument or capacity_exceeded).
Status read_file(const std::string& path, std::string& out);

/// Writes `bytes` to a temporary file beside `path`, then renames it onto `path`. On
/// failure (Errc::io, with the errno) the error's text has no path; the temp file never
/// survives.
Status write_file_atomic(const std::string& path, std::string_view bytes);

/// An error whose whole text is `what` (in the context, with no detail).
inline Error error_text(Errc code, std::string_view what, int sys_errno = 0) {
  return Error{code, sys_errno, "", ErrorContext(what)};
}
/// A malformed file or argument: Errc::invalid_argument with the text `what`.
inline Status invalid(std::string_view what) { return error_text(Errc::invalid_argument, what); }
/// A file larger than a reader's limit: Errc::capacity_exceeded with the text `what`.
inline Status too_large(std::string_view what) { return error_text(Errc::capacity_exceeded, what); }

/// The error `e` about the file `path`: its text becomes "<path>: <e's text>"; code and
/// errno are kept. When that does not fit the context, a path longer than kMinPathChars
/// loses its middle ("/data/.../x.pcd", down to kMinPathChars at the least), so the text
/// keeps the path's start, the file's name and what is wrong; what still does not fit is
/// cut at the end ("...").
inline constexpr std::size_t kMinPathChars = 48;
Error about_file(const std::string& path, const Error& e);
inline Unexpected<Error> fail(const std::string& path, const Error& e) {
  return unexpected(about_file(path, e));
}
/// The error "<path>: <what>" (Errc::invalid_argument unless `code` says otherwise).
inline Unexpected<Error> fail(const std::string& path, std::string_view what,
                              Errc code = Errc::invalid_argument) {
  return fail(path, error_text(code, what));
}

/// A token for an error message: quoted, at most 40 characters, non-printables as '?'.
std::string quote(std::string_view token);

/// Walks a text line by line. A line excludes its '\n' and a trailing '\r'.
class LineCursor {
 public:
  explicit LineCursor(std::string_view text, std::size_t first_line_number = 1)
      : text_(text), line_number_(first_line_number - 1) {}
  /// The next line, or false at the end of the text.
  bool next(std::string_view& line);
  /// Offset just past the last line returned (past its '\n').
  std::size_t pos() const { return pos_; }
  /// 1-based number of the last line returned.
  std::size_t line_number() const { return line_number_; }

 private:
  std::string_view text_;
  std::size_t pos_ = 0;
  std::size_t line_number_ = 0;
};

/// Splits on ASCII whitespace into `out` (cleared first); views point into `line`.
void split_ws(std::string_view line, std::vector<std::string_view>& out);

/// Strict parsers: the whole token must be a number ("nan", "inf" and a leading '+' are
/// accepted for floating point). Out-of-range floats become +-inf or 0, never UB.
bool parse_float(std::string_view token, float& out);
bool parse_double(std::string_view token, double& out);
bool parse_u64(std::string_view token, std::uint64_t& out);
bool parse_i64(std::string_view token, std::int64_t& out);

/// double -> float without undefined behaviour: magnitudes beyond FLT_MAX become +-inf.
float narrow_to_float(double v);

/// Unaligned little-endian load of a trivially copyable T from `p`.
template <typename T>
T load(const char* p) {
  T v;
  std::memcpy(&v, p, sizeof(T));
  return v;
}

/// Appends the bytes of a trivially copyable value.
template <typename T>
void append_raw(std::string& out, const T& v) {
  out.append(reinterpret_cast<const char*>(&v), sizeof(T));
}

/// Appends the shortest decimal text that reads back as exactly `v` ("nan" for NaN).
void append_number(std::string& out, float v);

/// Parsers of already-loaded file content (used by read_cloud to read a file once).
Result<Cloud> parse_pcd(const std::string& path, std::string_view bytes);
Result<Cloud> parse_ply(const std::string& path, std::string_view bytes);

}  // namespace sqpose::io::detail
