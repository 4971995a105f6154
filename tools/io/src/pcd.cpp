// SPDX-License-Identifier: BSD-3-Clause
// PCD (v0.6 / v0.7) reader and writer. The header is validated completely before any
// payload is touched; every payload access is checked against the bytes actually present,
// so a malformed or truncated file yields an error message, never an out-of-bounds read.
#include <lzf.h>

#include <cerrno>
#include <exception>
#include <limits>

#include "io_util.hpp"
#include "sqpose/io/cloud_io.hpp"

namespace sqpose::io {
namespace {

using detail::fail;
using detail::invalid;
using detail::quote;
using detail::too_large;

enum class PcdData { ascii, binary, binary_compressed };

struct PcdField {
  std::string name;
  char type = 'F';            // 'I', 'U' or 'F'
  std::uint32_t size = 4;     // bytes per element: 1, 2, 4 or 8
  std::uint32_t count = 1;    // elements per point
  std::uint64_t offset = 0;   // byte offset inside a point record
  std::uint64_t token = 0;    // index of the field's first value on an ascii line
};

struct PcdHeader {
  std::vector<PcdField> fields;
  std::uint64_t width = 0;
  std::uint64_t height = 0;
  std::uint64_t points = 0;
  std::uint64_t point_size = 0;        // bytes per point record (sum of SIZE * COUNT)
  std::uint64_t values_per_point = 0;  // values per ascii line (sum of COUNT)
  PcdData data = PcdData::ascii;
  std::size_t data_offset = 0;   // first byte after the DATA line
  std::size_t data_line = 0;     // line number of the DATA line
  int x = -1, y = -1, z = -1, label = -1;  // field indices
};

constexpr std::uint32_t kMaxCount = 1u << 20;          // elements of one field per point
constexpr std::uint64_t kMaxPointSize = 1u << 20;      // bytes per point record
constexpr std::uint64_t kMaxLzfRatio = 100;            // LZF cannot expand more than ~88x

// What the header's key lines say, before the fields are validated.
struct HeaderLines {
  std::vector<std::string_view> names, sizes, types, counts;
  bool have_fields = false, have_size = false, have_type = false, have_count = false,
       have_width = false, have_height = false, have_points = false, have_data = false,
       have_version = false, have_viewpoint = false;
};

// The DATA line's kind into h.data.
Status parse_data_kind(const std::vector<std::string_view>& tok, PcdHeader& h) {
  const std::string_view kind = tok.size() == 2 ? tok[1] : std::string_view{};
  if (kind == "ascii") {
    h.data = PcdData::ascii;
  } else if (kind == "binary") {
    h.data = PcdData::binary;
  } else if (kind == "binary_compressed") {
    h.data = PcdData::binary_compressed;
  } else {
    return invalid("unknown DATA type " + quote(tok.size() > 1 ? tok[1] : "") +
                   " (expected ascii, binary or binary_compressed)");
  }
  return {};
}

// Reads the key lines up to and including DATA into `k` (and WIDTH, HEIGHT, POINTS and
// the DATA line into `h`). A key seen twice, an unknown line or a malformed value is an
// error.
Status read_header_lines(std::string_view file, PcdHeader& h, HeaderLines& k) {
  detail::LineCursor lines(file);
  std::vector<std::string_view> tok;
  std::string_view line;
  auto one_uint = [&](std::string_view key, std::uint64_t& out) -> Status {
    if (tok.size() != 2 || !detail::parse_u64(tok[1], out)) {
      return invalid(std::string(key) + " needs one non-negative integer (line " +
                     std::to_string(lines.line_number()) + ": " + quote(line) + ")");
    }
    return {};
  };
  while (!k.have_data && lines.next(line)) {
    detail::split_ws(line, tok);
    if (tok.empty() || tok[0].front() == '#') continue;
    const std::string_view key = tok[0];
    bool* seen = nullptr;
    Status err;
    if (key == "VERSION") {
      seen = &k.have_version;
    } else if (key == "FIELDS" || key == "COLUMNS") {
      seen = &k.have_fields;
      k.names.assign(tok.begin() + 1, tok.end());
    } else if (key == "SIZE") {
      seen = &k.have_size;
      k.sizes.assign(tok.begin() + 1, tok.end());
    } else if (key == "TYPE") {
      seen = &k.have_type;
      k.types.assign(tok.begin() + 1, tok.end());
    } else if (key == "COUNT") {
      seen = &k.have_count;
      k.counts.assign(tok.begin() + 1, tok.end());
    } else if (key == "WIDTH") {
      seen = &k.have_width;
      err = one_uint(key, h.width);
    } else if (key == "HEIGHT") {
      seen = &k.have_height;
      err = one_uint(key, h.height);
    } else if (key == "POINTS") {
      seen = &k.have_points;
      err = one_uint(key, h.points);
    } else if (key == "VIEWPOINT") {
      seen = &k.have_viewpoint;
      double v = 0;
      bool ok = tok.size() == 8;
      for (std::size_t i = 1; ok && i < tok.size(); ++i) ok = detail::parse_double(tok[i], v);
      if (!ok) err = invalid("VIEWPOINT needs 7 numbers (line " + std::to_string(lines.line_number()) + ")");
    } else if (key == "DATA") {
      seen = &k.have_data;
      h.data_offset = lines.pos();
      h.data_line = lines.line_number();
      err = parse_data_kind(tok, h);
    } else {
      return invalid("not a PCD header: unknown line " + std::to_string(lines.line_number()) + " " +
                     quote(line));
    }
    if (*seen) return invalid("duplicate header key " + std::string(key));
    *seen = true;
    if (!err) return err;
  }
  return {};
}

// The required keys are there and FIELDS, SIZE, TYPE (and COUNT) list as many entries.
// COUNT defaults to 1; WIDTH/HEIGHT default to POINTS x 1 (old files).
Status check_keys(const HeaderLines& k, PcdHeader& h) {
  if (!k.have_fields) return invalid("missing header key FIELDS");
  if (!k.have_size) return invalid("missing header key SIZE");
  if (!k.have_type) return invalid("missing header key TYPE");
  if (!k.have_points) return invalid("missing header key POINTS");
  if (!k.have_data) return invalid("missing header key DATA (header not terminated)");
  if (!k.have_width && k.have_height) return invalid("missing header key WIDTH");
  if (!k.have_width) h.width = h.points;
  if (!k.have_height) h.height = 1;

  if (k.names.empty()) return invalid("FIELDS lists no fields");
  const auto mismatch = [&](const char* key, std::size_t n) {
    return invalid(std::string(key) + " has " + std::to_string(n) + " entries but FIELDS has " +
                   std::to_string(k.names.size()));
  };
  if (k.sizes.size() != k.names.size()) return mismatch("SIZE", k.sizes.size());
  if (k.types.size() != k.names.size()) return mismatch("TYPE", k.types.size());
  if (k.have_count && k.counts.size() != k.names.size()) return mismatch("COUNT", k.counts.size());
  return {};
}

// Field i from the SIZE, TYPE and COUNT entries, laid out after the fields before it;
// x, y, z (TYPE F, COUNT 1) and label (an integer TYPE) get their roles.
Status read_field(const HeaderLines& k, std::size_t i, PcdHeader& h) {
  PcdField& f = h.fields[i];
  f.name = std::string(k.names[i]);
  const std::string which = "field " + quote(f.name) + ": ";
  std::uint64_t size = 0, count = 1;
  if (!detail::parse_u64(k.sizes[i], size) || (size != 1 && size != 2 && size != 4 && size != 8)) {
    return invalid(which + "SIZE must be 1, 2, 4 or 8, got " + quote(k.sizes[i]));
  }
  if (k.types[i] != "I" && k.types[i] != "U" && k.types[i] != "F") {
    return invalid(which + "TYPE must be I, U or F, got " + quote(k.types[i]));
  }
  f.type = k.types[i].front();
  if (f.type == 'F' && size != 4 && size != 8) return invalid(which + "TYPE F needs SIZE 4 or 8");
  if (k.have_count && (!detail::parse_u64(k.counts[i], count) || count < 1 || count > kMaxCount)) {
    return invalid(which + "COUNT must be an integer in 1.." + std::to_string(kMaxCount) + ", got " +
                   quote(k.counts[i]));
  }
  f.size = static_cast<std::uint32_t>(size);
  f.count = static_cast<std::uint32_t>(count);
  f.offset = h.point_size;
  f.token = h.values_per_point;
  h.point_size += size * count;
  h.values_per_point += count;
  if (h.point_size > kMaxPointSize) {
    return too_large("point record larger than " + std::to_string(kMaxPointSize) + " bytes");
  }

  int* role = f.name == "x"       ? &h.x
              : f.name == "y"     ? &h.y
              : f.name == "z"     ? &h.z
              : f.name == "label" ? &h.label
                                  : nullptr;
  if (role == nullptr) return {};
  if (*role >= 0) return invalid(which + "appears twice in FIELDS");
  *role = static_cast<int>(i);
  if (role == &h.label) {
    if (f.type == 'F') return invalid(which + "must have an integer TYPE (U or I)");
  } else if (f.type != 'F' || f.count != 1) {
    return invalid(which + "must be TYPE F with COUNT 1");
  }
  return {};
}

// POINTS within the limit and equal to WIDTH * HEIGHT.
Status check_point_count(PcdHeader& h) {
  if (h.points > kMaxPoints) {
    return too_large("POINTS " + std::to_string(h.points) + " exceeds the limit of " +
                     std::to_string(kMaxPoints) + " points");
  }
  constexpr std::uint64_t kU32 = std::numeric_limits<std::uint32_t>::max();
  if (h.width > kU32 || h.height > kU32 || h.width * h.height != h.points) {
    return invalid("POINTS " + std::to_string(h.points) + " != WIDTH * HEIGHT (" +
                   std::to_string(h.width) + " x " + std::to_string(h.height) + ")");
  }
  // An empty cloud (WIDTH or HEIGHT 0, POINTS 0) is read as 0 x 1, the one shape of
  // an empty Cloud (height >= 1; found by the pcd fuzz target: 2 x 0).
  if (h.points == 0) {
    h.width = 0;
    h.height = 1;
  }
  return {};
}

// Parses and validates the whole header before any payload is touched.
Status parse_header(std::string_view file, PcdHeader& h) {
  HeaderLines k;
  SQPOSE_TRY(read_header_lines(file, h, k));
  SQPOSE_TRY(check_keys(k, h));
  h.fields.resize(k.names.size());
  for (std::size_t i = 0; i < k.names.size(); ++i) SQPOSE_TRY(read_field(k, i, h));
  if (h.x < 0 || h.y < 0 || h.z < 0) {
    return invalid(std::string("no field ") + (h.x < 0 ? "x" : h.y < 0 ? "y" : "z") +
                   " (FIELDS must include x, y and z)");
  }
  return check_point_count(h);
}

float read_coord(const PcdField& f, const char* p) {
  return f.size == 4 ? detail::load<float>(p) : detail::narrow_to_float(detail::load<double>(p));
}

std::uint32_t read_label(const PcdField& f, const char* p) {
  if (f.type == 'U') {
    switch (f.size) {
      case 1: return detail::load<std::uint8_t>(p);
      case 2: return detail::load<std::uint16_t>(p);
      case 4: return detail::load<std::uint32_t>(p);
      default: return static_cast<std::uint32_t>(detail::load<std::uint64_t>(p));
    }
  }
  switch (f.size) {
    case 1: return static_cast<std::uint32_t>(detail::load<std::int8_t>(p));
    case 2: return static_cast<std::uint32_t>(detail::load<std::int16_t>(p));
    case 4: return static_cast<std::uint32_t>(detail::load<std::int32_t>(p));
    default: return static_cast<std::uint32_t>(detail::load<std::int64_t>(p));
  }
}

// Sizes the cloud for the header's points; called only once the payload is known to fit.
void allocate(const PcdHeader& h, Cloud& c) {
  c.points.resize(static_cast<std::size_t>(h.points));
  if (h.label >= 0) c.labels.resize(static_cast<std::size_t>(h.points));
}

// Decodes points (and labels) from `base`, which holds points * point_size bytes, either
// point by point (binary) or field by field (decompressed binary_compressed).
void decode_binary(const char* base, const PcdHeader& h, bool by_field, Cloud& c) {
  auto at = [&](const PcdField& f, std::uint64_t i) {
    return by_field ? base + h.points * f.offset + i * f.size * f.count
                    : base + i * h.point_size + f.offset;
  };
  const PcdField& fx = h.fields[static_cast<std::size_t>(h.x)];
  const PcdField& fy = h.fields[static_cast<std::size_t>(h.y)];
  const PcdField& fz = h.fields[static_cast<std::size_t>(h.z)];
  for (std::uint64_t i = 0; i < h.points; ++i) {
    c.points[i] = Vec3f(read_coord(fx, at(fx, i)), read_coord(fy, at(fy, i)),
                        read_coord(fz, at(fz, i)));
  }
  if (h.label >= 0) {
    const PcdField& fl = h.fields[static_cast<std::size_t>(h.label)];
    for (std::uint64_t i = 0; i < h.points; ++i) c.labels[i] = read_label(fl, at(fl, i));
  }
}

Status decode_point_records(std::string_view body, const PcdHeader& h, Cloud& c) {
  const std::uint64_t need = h.points * h.point_size;
  if (need > body.size()) {
    return invalid("truncated binary data: " + std::to_string(h.points) + " points need " +
                   std::to_string(need) + " bytes, file has " + std::to_string(body.size()));
  }
  allocate(h, c);
  decode_binary(body.data(), h, /*by_field=*/false, c);
  return {};
}

// One ascii line's values (tok, one per value of every field) into point i.
Status decode_ascii_point(const std::vector<std::string_view>& tok, const PcdHeader& h,
                          std::uint64_t i, std::size_t line_number, Cloud& c) {
  const auto where = [&] { return "line " + std::to_string(line_number) + ": "; };
  if (tok.size() != h.values_per_point) {
    return invalid(where() + "expected " + std::to_string(h.values_per_point) + " values, found " +
                   std::to_string(tok.size()));
  }
  for (std::size_t fi = 0; fi < h.fields.size(); ++fi) {
    const PcdField& f = h.fields[fi];
    const int idx = static_cast<int>(fi);
    for (std::uint32_t k = 0; k < f.count; ++k) {
      const std::string_view t = tok[f.token + k];
      bool ok = true;
      if (idx == h.x || idx == h.y || idx == h.z) {
        float v = 0;
        double d = 0;
        ok = f.size == 4 ? detail::parse_float(t, v) : detail::parse_double(t, d);
        if (f.size == 8) v = detail::narrow_to_float(d);
        c.points[i][idx == h.x ? 0 : idx == h.y ? 1 : 2] = v;
      } else if (idx == h.label && k == 0) {
        std::uint64_t u = 0;
        std::int64_t s = 0;
        ok = f.type == 'U' ? detail::parse_u64(t, u) : detail::parse_i64(t, s);
        c.labels[i] = f.type == 'U' ? static_cast<std::uint32_t>(u) : static_cast<std::uint32_t>(s);
      } else {
        double d = 0;
        ok = detail::parse_double(t, d);
      }
      if (!ok) return invalid(where() + quote(t) + " is not a number (field " + quote(f.name) + ")");
    }
  }
  return {};
}

Status decode_ascii(std::string_view body, const PcdHeader& h, Cloud& c) {
  // Each point needs at least one character and one separator per value.
  if (h.points > 0 && h.points * h.values_per_point * 2 - 1 > body.size()) {
    return invalid("truncated ascii data: " + std::to_string(h.points) + " points of " +
                   std::to_string(h.values_per_point) + " values cannot fit in " +
                   std::to_string(body.size()) + " bytes");
  }
  allocate(h, c);
  detail::LineCursor lines(body, h.data_line + 1);
  std::vector<std::string_view> tok;
  std::string_view line;
  std::uint64_t i = 0;
  while (i < h.points && lines.next(line)) {
    detail::split_ws(line, tok);
    if (tok.empty()) continue;
    SQPOSE_TRY(decode_ascii_point(tok, h, i, lines.line_number(), c));
    ++i;
  }
  if (i < h.points) {
    return invalid("truncated ascii data: found " + std::to_string(i) + " of " +
                   std::to_string(h.points) + " points");
  }
  return {};
}

Status decode_compressed(std::string_view body, const PcdHeader& h, Cloud& c) {
  if (body.size() < 8) return invalid("truncated binary_compressed data: missing the 8-byte size header");
  const std::uint64_t csize = detail::load<std::uint32_t>(body.data());
  const std::uint64_t usize = detail::load<std::uint32_t>(body.data() + 4);
  const std::uint64_t need = h.points * h.point_size;
  if (usize != need) {
    return invalid("binary_compressed uncompressed size " + std::to_string(usize) +
                   " does not match POINTS * point size = " + std::to_string(need));
  }
  if (need > detail::kMaxPayloadBytes) {
    return too_large("binary_compressed payload of " + std::to_string(need) +
                     " bytes exceeds the limit of " + std::to_string(detail::kMaxPayloadBytes));
  }
  if (csize > body.size() - 8) {
    return invalid("truncated binary_compressed data: compressed size " + std::to_string(csize) +
                   " but only " + std::to_string(body.size() - 8) + " bytes follow");
  }
  if (need == 0) {
    allocate(h, c);  // header-only cloud (POINTS 0), or fields with no points
    return {};
  }
  if (csize == 0 || usize > csize * kMaxLzfRatio) {
    return invalid("binary_compressed sizes are impossible: " + std::to_string(csize) +
                   " compressed bytes cannot hold " + std::to_string(usize) + " bytes");
  }
  allocate(h, c);
  std::vector<char> raw(static_cast<std::size_t>(need));
  errno = 0;
  const unsigned got = lzf_decompress(body.data() + 8, static_cast<unsigned>(csize), raw.data(),
                                      static_cast<unsigned>(need));
  if (got == 0) {
    return invalid(std::string("LZF decompression failed: ") +
                   (errno == E2BIG ? "data larger than the declared uncompressed size" : "corrupt LZF data"));
  }
  if (got != need) {
    return invalid("LZF block decompressed to " + std::to_string(got) + " bytes, expected " +
                   std::to_string(need));
  }
  decode_binary(raw.data(), h, /*by_field=*/true, c);
  return {};
}

// The layout a writer gives a cloud: DATA mode, WIDTH x HEIGHT and whether it has labels.
struct PcdLayout {
  PcdData mode = PcdData::binary;
  std::uint64_t width = 0, height = 0;
  bool labels = false;
  std::uint64_t point_size = 12;  // bytes per point: x y z (F4), label (U4)
};

Status plan_layout(const Cloud& cloud, std::string_view data, PcdLayout& l) {
  if (data == "ascii") {
    l.mode = PcdData::ascii;
  } else if (data == "binary") {
    l.mode = PcdData::binary;
  } else if (data == "binary_compressed") {
    l.mode = PcdData::binary_compressed;
  } else {
    return invalid("unknown PCD DATA type " + quote(data) + " (use ascii, binary or binary_compressed)");
  }
  const std::uint64_t n = cloud.points.size();
  l.width = (cloud.width == 0 && cloud.height == 1) ? n : cloud.width;
  l.height = cloud.height;
  if (l.width * l.height != n) {
    return invalid("WIDTH * HEIGHT (" + std::to_string(l.width) + " x " + std::to_string(l.height) +
                   ") != number of points " + std::to_string(n));
  }
  l.labels = !cloud.labels.empty();
  if (l.labels && cloud.labels.size() != n) {
    return invalid("labels has " + std::to_string(cloud.labels.size()) + " entries for " +
                   std::to_string(n) + " points");
  }
  l.point_size = l.labels ? 16 : 12;
  if (l.mode == PcdData::binary_compressed && n * l.point_size > std::numeric_limits<unsigned>::max()) {
    return too_large("cloud too large for binary_compressed");
  }
  return {};
}

void append_ascii_points(const Cloud& cloud, bool labels, std::string& out) {
  for (std::size_t i = 0; i < cloud.points.size(); ++i) {
    const Vec3f& p = cloud.points[i];
    detail::append_number(out, p.x());
    out += ' ';
    detail::append_number(out, p.y());
    out += ' ';
    detail::append_number(out, p.z());
    if (labels) out += ' ' + std::to_string(cloud.labels[i]);
    out += '\n';
  }
}

void append_point_records(const Cloud& cloud, const PcdLayout& l, std::string& out) {
  out.reserve(out.size() + cloud.points.size() * l.point_size);
  for (std::size_t i = 0; i < cloud.points.size(); ++i) {
    const Vec3f& p = cloud.points[i];
    detail::append_raw(out, p.x());
    detail::append_raw(out, p.y());
    detail::append_raw(out, p.z());
    if (l.labels) detail::append_raw(out, cloud.labels[i]);
  }
}

// Field by field: all x, then all y, all z (then all labels), LZF-compressed, after the
// compressed and uncompressed sizes.
Status append_compressed_columns(const Cloud& cloud, const PcdLayout& l, std::string& out) {
  std::string columns;
  columns.reserve(cloud.points.size() * l.point_size);
  for (int axis = 0; axis < 3; ++axis) {
    for (const Vec3f& p : cloud.points) detail::append_raw(columns, p[axis]);
  }
  if (l.labels) {
    for (std::uint32_t label : cloud.labels) detail::append_raw(columns, label);
  }
  std::string packed(columns.size() + columns.size() / 16 + 64, '\0');
  unsigned csize = 0;
  if (!columns.empty()) {
    csize = lzf_compress(columns.data(), static_cast<unsigned>(columns.size()), packed.data(),
                         static_cast<unsigned>(packed.size()));
    if (csize == 0) return invalid("LZF compression failed");
  }
  detail::append_raw(out, static_cast<std::uint32_t>(csize));
  detail::append_raw(out, static_cast<std::uint32_t>(columns.size()));
  out.append(packed.data(), csize);
  return {};
}

Status build_pcd(const Cloud& cloud, std::string_view data, std::string& out) {
  PcdLayout l;
  SQPOSE_TRY(plan_layout(cloud, data, l));
  out = "# .PCD v0.7 - Point Cloud Data file format\nVERSION 0.7\n";
  out += l.labels ? "FIELDS x y z label\nSIZE 4 4 4 4\nTYPE F F F U\nCOUNT 1 1 1 1\n"
                  : "FIELDS x y z\nSIZE 4 4 4\nTYPE F F F\nCOUNT 1 1 1\n";
  out += "WIDTH " + std::to_string(l.width) + "\nHEIGHT " + std::to_string(l.height) +
         "\nVIEWPOINT 0 0 0 1 0 0 0\nPOINTS " + std::to_string(cloud.points.size()) + "\nDATA " +
         std::string(data) + "\n";
  switch (l.mode) {
    case PcdData::ascii: append_ascii_points(cloud, l.labels, out); break;
    case PcdData::binary: append_point_records(cloud, l, out); break;
    case PcdData::binary_compressed: return append_compressed_columns(cloud, l, out);
  }
  return {};
}

}  // namespace

namespace detail {

Result<Cloud> parse_pcd(const std::string& path, std::string_view bytes) {
  if (bytes.empty()) return fail(path, "empty file");
  PcdHeader h;
  if (Status s = parse_header(bytes, h); !s) return fail(path, s.error());

  Cloud c;
  c.width = static_cast<std::uint32_t>(h.width);
  c.height = static_cast<std::uint32_t>(h.height);
  const std::string_view body = bytes.substr(h.data_offset);
  Status s;
  switch (h.data) {
    case PcdData::ascii: s = decode_ascii(body, h, c); break;
    case PcdData::binary: s = decode_point_records(body, h, c); break;
    case PcdData::binary_compressed: s = decode_compressed(body, h, c); break;
  }
  if (!s) return fail(path, s.error());
  return c;
}

}  // namespace detail

Result<Cloud> read_pcd(const std::string& path) {
  try {
    std::string bytes;
    if (Status s = detail::read_file(path, bytes); !s) return fail(path, s.error());
    return detail::parse_pcd(path, bytes);
  } catch (const std::exception& e) {
    return fail(path, std::string("cannot read PCD: ") + e.what(), Errc::io);
  }
}

Status write_pcd(const std::string& path, const Cloud& cloud, std::string_view data) {
  try {
    std::string bytes;
    Status s = build_pcd(cloud, data, bytes);
    if (s) s = detail::write_file_atomic(path, bytes);
    if (!s) return fail(path, s.error());
    return {};
  } catch (const std::exception& e) {
    return fail(path, std::string("cannot write PCD: ") + e.what(), Errc::io);
  }
}

}  // namespace sqpose::io
