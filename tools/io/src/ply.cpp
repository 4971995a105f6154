// SPDX-License-Identifier: BSD-3-Clause
// PLY 1.0 reader (ascii, binary little/big endian) and writer. Only the vertex positions
// are kept; elements before the vertices are walked and skipped, those after are ignored.
// Every binary access is bounds-checked and element counts are checked against the data
// size before anything is allocated, so malformed files give an error, not a crash.
#include <algorithm>
#include <array>
#include <exception>

#include "io_util.hpp"
#include "sqpose/io/cloud_io.hpp"

namespace sqpose::io {
namespace {

using detail::fail;
using detail::invalid;
using detail::quote;
using detail::too_large;

enum class PlyType : std::uint8_t { i8, u8, i16, u16, i32, u32, f32, f64 };
enum class PlyFormat { ascii, binary_le, binary_be };

bool ply_type(std::string_view name, PlyType& t) {
  struct Name {
    std::string_view name;
    PlyType type;
  };
  static constexpr std::array<Name, 16> kNames{{
      {"char", PlyType::i8},     {"int8", PlyType::i8},     {"uchar", PlyType::u8},
      {"uint8", PlyType::u8},    {"short", PlyType::i16},   {"int16", PlyType::i16},
      {"ushort", PlyType::u16},  {"uint16", PlyType::u16},  {"int", PlyType::i32},
      {"int32", PlyType::i32},   {"uint", PlyType::u32},    {"uint32", PlyType::u32},
      {"float", PlyType::f32},   {"float32", PlyType::f32}, {"double", PlyType::f64},
      {"float64", PlyType::f64},
  }};
  for (const Name& n : kNames) {
    if (n.name == name) {
      t = n.type;
      return true;
    }
  }
  return false;
}

std::size_t type_size(PlyType t) {
  switch (t) {
    case PlyType::i8: case PlyType::u8: return 1;
    case PlyType::i16: case PlyType::u16: return 2;
    case PlyType::i32: case PlyType::u32: case PlyType::f32: return 4;
    case PlyType::f64: return 8;
  }
  return 1;
}

struct PlyProperty {
  std::string name;
  PlyType type = PlyType::f32;  // the item type for lists
  bool is_list = false;
  PlyType count_type = PlyType::u8;
  int axis = -1;  // 0, 1, 2 for x, y, z of the vertex element
};

struct PlyElement {
  std::string name;
  std::uint64_t count = 0;
  std::vector<PlyProperty> props;
};

struct PlyHeader {
  PlyFormat format = PlyFormat::ascii;
  std::vector<PlyElement> elements;
  std::size_t vertex = 0;       // index of the vertex element
  std::size_t data_offset = 0;  // first byte after end_header
  std::size_t data_line = 0;    // line number of end_header
};

Status parse_header(std::string_view file, PlyHeader& h) {
  detail::LineCursor lines(file);
  std::string_view line;
  if (!lines.next(line) || line != "ply") return invalid("not a PLY file (missing 'ply' magic line)");
  std::vector<std::string_view> tok;
  bool have_format = false, have_end = false;
  while (!have_end && lines.next(line)) {
    detail::split_ws(line, tok);
    const std::string where = " (line " + std::to_string(lines.line_number()) + ")";
    if (tok.empty()) continue;
    const std::string_view key = tok[0];
    if (key == "comment" || key == "obj_info") continue;
    if (key == "end_header") {
      have_end = true;
    } else if (key == "format") {
      if (have_format) return invalid("duplicate format line" + where);
      have_format = true;
      const std::string_view f = tok.size() > 1 ? tok[1] : std::string_view{};
      if (tok.size() != 3 || (tok[2] != "1.0" && tok[2] != "1")) {
        return invalid("unsupported PLY format line " + quote(line) + " (need version 1.0)");
      }
      if (f == "ascii") {
        h.format = PlyFormat::ascii;
      } else if (f == "binary_little_endian") {
        h.format = PlyFormat::binary_le;
      } else if (f == "binary_big_endian") {
        h.format = PlyFormat::binary_be;
      } else {
        return invalid("unknown PLY format " + quote(f) + where);
      }
    } else if (key == "element") {
      std::int64_t count = 0;
      if (tok.size() != 3 || !detail::parse_i64(tok[2], count)) {
        return invalid("bad element line " + quote(line) + where);
      }
      if (count < 0) return invalid("element " + quote(tok[1]) + " has a negative count " + quote(tok[2]));
      h.elements.push_back(PlyElement{std::string(tok[1]), static_cast<std::uint64_t>(count), {}});
    } else if (key == "property") {
      if (h.elements.empty()) return invalid("property before any element" + where);
      PlyProperty p;
      std::size_t name_at = 2;
      if (tok.size() >= 2 && tok[1] == "list") {
        if (tok.size() != 5) return invalid("bad list property line " + quote(line) + where);
        p.is_list = true;
        if (!ply_type(tok[2], p.count_type)) return invalid("unknown PLY property type " + quote(tok[2]) + where);
        if (p.count_type == PlyType::f32 || p.count_type == PlyType::f64) {
          return invalid("list count type must be an integer type, got " + quote(tok[2]) + where);
        }
        if (!ply_type(tok[3], p.type)) return invalid("unknown PLY property type " + quote(tok[3]) + where);
        name_at = 4;
      } else {
        if (tok.size() != 3) return invalid("bad property line " + quote(line) + where);
        if (!ply_type(tok[1], p.type)) return invalid("unknown PLY property type " + quote(tok[1]) + where);
      }
      p.name = std::string(tok[name_at]);
      h.elements.back().props.push_back(std::move(p));
    } else {
      return invalid("unknown PLY header line " + quote(line) + where);
    }
  }
  if (!have_end) return invalid("missing end_header (header not terminated)");
  if (!have_format) return invalid("missing format line");
  h.data_offset = lines.pos();
  h.data_line = lines.line_number();

  const auto vertex = std::find_if(h.elements.begin(), h.elements.end(),
                                   [](const PlyElement& e) { return e.name == "vertex"; });
  if (vertex == h.elements.end()) return invalid("no element vertex");
  h.vertex = static_cast<std::size_t>(vertex - h.elements.begin());
  if (vertex->count > kMaxPoints) {
    return too_large("vertex count " + std::to_string(vertex->count) + " exceeds the limit of " +
                     std::to_string(kMaxPoints) + " points");
  }
  for (int axis = 0; axis < 3; ++axis) {
    const char* const name = axis == 0 ? "x" : axis == 1 ? "y" : "z";
    int found = 0;
    for (PlyProperty& p : vertex->props) {
      if (p.name != name) continue;
      if (p.is_list) return invalid(std::string("vertex property ") + name + " must not be a list");
      if (found++ == 0) p.axis = axis;
    }
    if (found == 0) return invalid(std::string("vertex element has no property ") + name);
    if (found > 1) return invalid(std::string("vertex property ") + name + " appears twice");
  }
  return {};
}

// Decodes one binary scalar at p (which has type_size(t) readable bytes).
double decode_scalar(const char* p, PlyType t, bool big_endian) {
  std::array<char, 8> b{};
  const std::size_t n = type_size(t);
  std::copy(p, p + n, b.begin());
  if (big_endian) std::reverse(b.begin(), b.begin() + static_cast<std::ptrdiff_t>(n));
  switch (t) {
    case PlyType::i8: return detail::load<std::int8_t>(b.data());
    case PlyType::u8: return detail::load<std::uint8_t>(b.data());
    case PlyType::i16: return detail::load<std::int16_t>(b.data());
    case PlyType::u16: return detail::load<std::uint16_t>(b.data());
    case PlyType::i32: return detail::load<std::int32_t>(b.data());
    case PlyType::u32: return detail::load<std::uint32_t>(b.data());
    case PlyType::f32: return detail::load<float>(b.data());
    case PlyType::f64: return detail::load<double>(b.data());
  }
  return 0.0;
}

// Smallest number of bytes one instance of `e` can occupy in a binary file.
std::uint64_t min_instance_size(const PlyElement& e) {
  std::uint64_t n = 0;
  for (const PlyProperty& p : e.props) n += type_size(p.is_list ? p.count_type : p.type);
  return n;
}

// Reads the binary instances of element `e` starting at `pos`; stores the positions if
// `out` is given (the vertex element).
Status read_binary_element(std::string_view data, std::size_t& pos, const PlyElement& e,
                           bool big_endian, std::vector<Vec3f>* out) {
  const std::uint64_t min_size = min_instance_size(e);
  if (min_size == 0) return {};  // no properties: instances occupy no bytes
  if (e.count > (data.size() - pos) / min_size) {
    return invalid("truncated binary data: element " + quote(e.name) + " needs at least " +
                   std::to_string(e.count) + " x " + std::to_string(min_size) + " bytes, " +
                   std::to_string(data.size() - pos) + " remain");
  }
  if (out != nullptr) out->resize(static_cast<std::size_t>(e.count));
  for (std::uint64_t i = 0; i < e.count; ++i) {
    float xyz[3] = {0, 0, 0};
    for (const PlyProperty& p : e.props) {
      const std::size_t head = type_size(p.is_list ? p.count_type : p.type);
      if (data.size() - pos < head) {
        return invalid("truncated binary data in element " + quote(e.name) + " instance " + std::to_string(i));
      }
      const double v = decode_scalar(data.data() + pos, p.is_list ? p.count_type : p.type, big_endian);
      pos += head;
      if (!p.is_list) {
        if (p.axis >= 0) xyz[p.axis] = detail::narrow_to_float(v);
        continue;
      }
      if (v < 0) return invalid("negative list length in element " + quote(e.name) + " instance " + std::to_string(i));
      const std::uint64_t skip = static_cast<std::uint64_t>(v) * type_size(p.type);
      if (data.size() - pos < skip) {
        return invalid("truncated binary data in element " + quote(e.name) + " instance " + std::to_string(i));
      }
      pos += static_cast<std::size_t>(skip);
    }
    if (out != nullptr) (*out)[i] = Vec3f(xyz[0], xyz[1], xyz[2]);
  }
  return {};
}

// Reads the ascii instances (one per non-empty line) of element `e`; stores the positions
// if `out` is given. Lines of elements that are skipped are not validated.
Status read_ascii_element(detail::LineCursor& lines, std::size_t remaining_bytes,
                          const PlyElement& e, std::vector<Vec3f>* out) {
  // Each instance needs at least one character and one separator per property (the
  // last line may lack its newline).
  if (!e.props.empty() && e.count > (remaining_bytes + 1) / (2 * e.props.size())) {
    return invalid("truncated ascii data: element " + quote(e.name) + " has " + std::to_string(e.count) +
                   " instances but only " + std::to_string(remaining_bytes) + " bytes remain");
  }
  if (e.props.empty()) return {};
  if (out != nullptr) out->resize(static_cast<std::size_t>(e.count));
  std::vector<std::string_view> tok;
  std::string_view line;
  for (std::uint64_t i = 0; i < e.count; ++i) {
    do {
      if (!lines.next(line)) {
        return invalid("truncated ascii data: element " + quote(e.name) + " has " + std::to_string(i) +
                       " of " + std::to_string(e.count) + " lines");
      }
      detail::split_ws(line, tok);
    } while (tok.empty());
    if (out == nullptr) continue;
    const auto where = [&] { return "line " + std::to_string(lines.line_number()) + ": "; };
    float xyz[3] = {0, 0, 0};
    std::size_t t = 0;
    for (const PlyProperty& p : e.props) {
      if (t >= tok.size()) {
        return invalid(where() + "too few values for element " + quote(e.name) + " (found " +
                       std::to_string(tok.size()) + ")");
      }
      const std::string_view value = tok[t++];
      if (p.is_list) {
        std::int64_t n = 0;
        if (!detail::parse_i64(value, n)) return invalid(where() + "list length " + quote(value) + " is not an integer");
        if (n < 0) return invalid(where() + "negative list length " + quote(value));
        if (static_cast<std::uint64_t>(n) > tok.size() - t) {
          return invalid(where() + "list " + quote(p.name) + " has fewer than " + std::to_string(n) + " values");
        }
        for (std::int64_t k = 0; k < n; ++k) {
          double d = 0;
          if (!detail::parse_double(tok[t++], d)) return invalid(where() + quote(tok[t - 1]) + " is not a number");
        }
        continue;
      }
      bool ok = false;
      float f = 0;
      if (p.type == PlyType::f32) {
        ok = detail::parse_float(value, f);
      } else {
        double d = 0;
        ok = detail::parse_double(value, d);
        f = detail::narrow_to_float(d);
      }
      if (!ok) return invalid(where() + quote(value) + " is not a number (property " + quote(p.name) + ")");
      if (p.axis >= 0) xyz[p.axis] = f;
    }
    if (t != tok.size()) {
      return invalid(where() + "too many values for element " + quote(e.name) + " (expected " +
                     std::to_string(t) + ", found " + std::to_string(tok.size()) + ")");
    }
    (*out)[i] = Vec3f(xyz[0], xyz[1], xyz[2]);
  }
  return {};
}

void build_ply(std::span<const Vec3f> points, bool binary, std::string& out) {
  out = "ply\nformat ";
  out += binary ? "binary_little_endian" : "ascii";
  out += " 1.0\ncomment written by sqpose\nelement vertex " + std::to_string(points.size()) +
         "\nproperty float x\nproperty float y\nproperty float z\nend_header\n";
  if (binary) {
    out.reserve(out.size() + points.size() * 12);
    for (const Vec3f& p : points) {
      detail::append_raw(out, p.x());
      detail::append_raw(out, p.y());
      detail::append_raw(out, p.z());
    }
    return;
  }
  for (const Vec3f& p : points) {
    detail::append_number(out, p.x());
    out += ' ';
    detail::append_number(out, p.y());
    out += ' ';
    detail::append_number(out, p.z());
    out += '\n';
  }
}

}  // namespace

namespace detail {

Result<Cloud> parse_ply(const std::string& path, std::string_view bytes) {
  if (bytes.empty()) return fail(path, "empty file");
  PlyHeader h;
  if (Status s = parse_header(bytes, h); !s) return fail(path, s.error());

  Cloud c;
  Status s;
  if (h.format == PlyFormat::ascii) {
    detail::LineCursor lines(bytes.substr(h.data_offset), h.data_line + 1);
    for (std::size_t i = 0; i <= h.vertex && s; ++i) {
      const std::size_t remaining = bytes.size() - h.data_offset - lines.pos();
      s = read_ascii_element(lines, remaining, h.elements[i], i == h.vertex ? &c.points : nullptr);
    }
  } else {
    std::size_t pos = h.data_offset;
    const bool big_endian = h.format == PlyFormat::binary_be;
    for (std::size_t i = 0; i <= h.vertex && s; ++i) {
      s = read_binary_element(bytes, pos, h.elements[i], big_endian,
                              i == h.vertex ? &c.points : nullptr);
    }
  }
  if (!s) return fail(path, s.error());
  c.width = static_cast<std::uint32_t>(c.points.size());
  c.height = 1;
  return c;
}

}  // namespace detail

Result<Cloud> read_ply(const std::string& path) {
  try {
    std::string bytes;
    if (Status s = detail::read_file(path, bytes); !s) return fail(path, s.error());
    return detail::parse_ply(path, bytes);
  } catch (const std::exception& e) {
    return fail(path, std::string("cannot read PLY: ") + e.what(), Errc::io);
  }
}

Status write_ply(const std::string& path, std::span<const Vec3f> points, bool binary) {
  try {
    std::string bytes;
    build_ply(points, binary, bytes);
    if (Status s = detail::write_file_atomic(path, bytes); !s) return fail(path, s.error());
    return {};
  } catch (const std::exception& e) {
    return fail(path, std::string("cannot write PLY: ") + e.what(), Errc::io);
  }
}

}  // namespace sqpose::io
