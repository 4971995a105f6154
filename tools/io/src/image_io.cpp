// SPDX-License-Identifier: BSD-3-Clause
// Depth PNG / PGM readers and the RGB PNG writer (image_io.hpp). libpng reports errors by
// longjmp: each libpng call sequence runs in a function whose own locals are all trivial,
// with the C++ objects (vectors, strings) owned by its caller, so no destructor is skipped.
#include "sqpose/io/image_io.hpp"

#include <png.h>

#include <algorithm>
#include <cctype>
#include <csetjmp>
#include <cstring>
#include <exception>
#include <filesystem>

#include "io_util.hpp"

namespace sqpose::io {
namespace {

using detail::fail;
using detail::invalid;

struct PngErrorState {
  char message[200];
};

[[noreturn]] void png_error_fn(png_structp png, png_const_charp msg) {
  auto* st = static_cast<PngErrorState*>(png_get_error_ptr(png));
  std::snprintf(st->message, sizeof st->message, "%s", msg ? msg : "libpng error");
  png_longjmp(png, 1);
}
void png_warning_fn(png_structp, png_const_charp) {}

struct MemoryReader {
  const unsigned char* data;
  std::size_t size;
  std::size_t pos;
};

void png_read_mem(png_structp png, png_bytep out, png_size_t n) {
  auto* r = static_cast<MemoryReader*>(png_get_io_ptr(png));
  if (n > r->size - r->pos) png_error(png, "file truncated");
  std::memcpy(out, r->data + r->pos, n);
  r->pos += n;
}

/// What the caller owns for a decode (the longjmp never skips its destructors).
struct PngDecode {
  std::vector<std::uint16_t>* samples;
  std::vector<png_bytep>* rows;
  std::uint32_t width, height;
  const char* refusal;  // a non-libpng reason to refuse the file
};

// Returns false with st.message / d.refusal set on failure.
bool decode_png(MemoryReader& reader, PngDecode& d, PngErrorState& st) {
  png_structp png = png_create_read_struct(PNG_LIBPNG_VER_STRING, &st, png_error_fn, png_warning_fn);
  if (!png) {
    std::snprintf(st.message, sizeof st.message, "cannot create a PNG reader");
    return false;
  }
  png_infop info = png_create_info_struct(png);
  if (!info) {
    png_destroy_read_struct(&png, nullptr, nullptr);
    std::snprintf(st.message, sizeof st.message, "cannot create a PNG reader");
    return false;
  }
  if (setjmp(png_jmpbuf(png))) {
    png_destroy_read_struct(&png, &info, nullptr);
    return false;
  }
  png_set_user_limits(png, 1u << 16, 1u << 16);
  png_set_read_fn(png, &reader, png_read_mem);
  png_read_info(png, info);
  const png_uint_32 w = png_get_image_width(png, info), h = png_get_image_height(png, info);
  const int depth = png_get_bit_depth(png, info), type = png_get_color_type(png, info);
  if (type != PNG_COLOR_TYPE_GRAY || depth != 16 || png_get_interlace_type(png, info) != PNG_INTERLACE_NONE) {
    d.refusal = type != PNG_COLOR_TYPE_GRAY ? "not a greyscale PNG (a depth PNG is 16-bit greyscale)"
                : depth != 16                ? "not a 16-bit PNG (a depth PNG is 16-bit greyscale)"
                                             : "interlaced PNG not supported";
    png_destroy_read_struct(&png, &info, nullptr);
    return false;
  }
  if (static_cast<std::uint64_t>(w) * h > kMaxImagePixels || w == 0 || h == 0) {
    d.refusal = "image size out of range";
    png_destroy_read_struct(&png, &info, nullptr);
    return false;
  }
  if (std::endian::native == std::endian::little) png_set_swap(png);
  d.width = w;
  d.height = h;
  d.samples->resize(static_cast<std::size_t>(w) * h);
  d.rows->resize(h);
  for (png_uint_32 v = 0; v < h; ++v)
    (*d.rows)[v] = reinterpret_cast<png_bytep>(d.samples->data() + static_cast<std::size_t>(v) * w);
  png_read_image(png, d.rows->data());
  png_read_end(png, nullptr);
  png_destroy_read_struct(&png, &info, nullptr);
  return true;
}

void png_write_mem(png_structp png, png_bytep data, png_size_t n) {
  static_cast<std::string*>(png_get_io_ptr(png))->append(reinterpret_cast<const char*>(data), n);
}
void png_flush_mem(png_structp) {}

bool encode_png(std::string& out, std::uint32_t w, std::uint32_t h, const std::uint8_t* rgb,
                std::vector<png_bytep>& rows, PngErrorState& st) {
  png_structp png = png_create_write_struct(PNG_LIBPNG_VER_STRING, &st, png_error_fn, png_warning_fn);
  if (!png) return false;
  png_infop info = png_create_info_struct(png);
  if (!info) {
    png_destroy_write_struct(&png, nullptr);
    return false;
  }
  if (setjmp(png_jmpbuf(png))) {
    png_destroy_write_struct(&png, &info);
    return false;
  }
  png_set_write_fn(png, &out, png_write_mem, png_flush_mem);
  png_set_IHDR(png, info, w, h, 8, PNG_COLOR_TYPE_RGB, PNG_INTERLACE_NONE,
               PNG_COMPRESSION_TYPE_DEFAULT, PNG_FILTER_TYPE_DEFAULT);
  png_write_info(png, info);
  for (std::uint32_t v = 0; v < h; ++v)
    rows[v] = const_cast<png_bytep>(rgb + static_cast<std::size_t>(v) * w * 3);
  png_write_image(png, rows.data());
  png_write_end(png, nullptr);
  png_destroy_write_struct(&png, &info);
  return true;
}

// Skips whitespace and '#' comments of a PNM header.
void skip_space(std::string_view s, std::size_t& pos) {
  while (pos < s.size()) {
    if (std::isspace(static_cast<unsigned char>(s[pos]))) {
      ++pos;
    } else if (s[pos] == '#') {
      while (pos < s.size() && s[pos] != '\n') ++pos;
    } else {
      break;
    }
  }
}

bool header_uint(std::string_view s, std::size_t& pos, std::uint64_t& out) {
  skip_space(s, pos);
  const std::size_t start = pos;
  while (pos < s.size() && std::isdigit(static_cast<unsigned char>(s[pos])) && pos - start < 12) ++pos;
  return pos > start && detail::parse_u64(s.substr(start, pos - start), out);
}

// The PGM header: "P5", width, height, maxval, one whitespace byte; `pos` ends at the
// first sample byte.
struct PgmHeader {
  std::uint64_t width = 0, height = 0, maxval = 0;
  std::size_t pos = 0;
};

Status parse_pgm_header(std::string_view s, PgmHeader& h) {
  if (s.size() < 2 || s[0] != 'P' || s[1] != '5') return invalid("not a binary PGM (the file must start with P5)");
  h.pos = 2;
  if (!header_uint(s, h.pos, h.width) || !header_uint(s, h.pos, h.height) || !header_uint(s, h.pos, h.maxval))
    return invalid("PGM header needs width, height and maxval");
  if (h.pos >= s.size() || !std::isspace(static_cast<unsigned char>(s[h.pos])))
    return invalid("PGM header must end with one whitespace byte");
  ++h.pos;
  // Each side first: two 12-digit sides would wrap their 64-bit product (to 0 for 2^32 x 2^32).
  if (h.width == 0 || h.height == 0 || h.width > kMaxImagePixels || h.height > kMaxImagePixels ||
      h.width * h.height > kMaxImagePixels)
    return detail::too_large("PGM image size out of range");
  if (h.maxval < 256 || h.maxval > 65535)
    return invalid("PGM maxval " + std::to_string(h.maxval) + " is not a 16-bit depth image (needs 256..65535)");
  const std::uint64_t need = h.width * h.height * 2;
  if (s.size() - h.pos < need)
    return invalid("PGM data truncated: " + std::to_string(s.size() - h.pos) + " bytes for " + std::to_string(need));
  return {};
}

// The byte order: little-endian (libfreenect) when all but at most one sample in a
// thousand read that way fit the Kinect's 11 bits and more do so than read big-endian
// (a genuine big-endian frame fits 11 bits read little-endian only where its low byte
// is <= 7, about 3 % of the samples).
bool pgm_little_endian(const unsigned char* p, std::size_t n) {
  std::size_t le_fit = 0, be_fit = 0;
  for (std::size_t i = 0; i < n; ++i) {
    const unsigned le = p[2 * i] | (p[2 * i + 1] << 8u), be = (p[2 * i] << 8u) | p[2 * i + 1];
    le_fit += le <= 2047;
    be_fit += be <= 2047;
  }
  return le_fit > be_fit && n - le_fit <= n / 1000;
}

// The samples in img's byte order. In a little-endian frame the few that do not fit 11
// bits are damaged samples: they become 2047, no reading, and are counted, so one bad
// sample neither flips the frame's byte order nor loses it.
Status decode_pgm_samples(const unsigned char* p, DepthImageFile& img) {
  for (std::size_t i = 0; i < img.samples.size(); ++i) {
    unsigned v = img.little_endian ? (p[2 * i] | (p[2 * i + 1] << 8u)) : ((p[2 * i] << 8u) | p[2 * i + 1]);
    if (img.little_endian && v > 2047) {
      v = 2047;
      ++img.damaged_samples;
    }
    if (v > img.maxval)
      return invalid("PGM sample " + std::to_string(v) + " above maxval " + std::to_string(img.maxval) +
                     " at pixel " + std::to_string(i));
    img.samples[i] = static_cast<std::uint16_t>(v);
  }
  return {};
}

}  // namespace

Result<DepthImageFile> read_depth_png(const std::string& path) {
  try {
    std::string bytes;
    if (Status s = detail::read_file(path, bytes); !s) return fail(path, s.error());
    if (bytes.size() < 8 || png_sig_cmp(reinterpret_cast<png_const_bytep>(bytes.data()), 0, 8) != 0)
      return fail(path, "not a PNG file (bad signature)");
    MemoryReader reader{reinterpret_cast<const unsigned char*>(bytes.data()), bytes.size(), 0};
    DepthImageFile img;
    std::vector<png_bytep> rows;
    PngDecode d{&img.samples, &rows, 0, 0, nullptr};
    PngErrorState st{};
    if (!decode_png(reader, d, st)) return fail(path, d.refusal ? d.refusal : std::string("PNG: ") + st.message);
    img.width = d.width;
    img.height = d.height;
    img.maxval = 65535;
    return img;
  } catch (const std::exception& e) {
    return fail(path, std::string("cannot read PNG: ") + e.what(), Errc::io);
  }
}

Result<DepthImageFile> read_depth_pgm(const std::string& path) {
  try {
    std::string bytes;
    if (Status s = detail::read_file(path, bytes); !s) return fail(path, s.error());
    const std::string_view s(bytes);
    PgmHeader h;
    if (Status st = parse_pgm_header(s, h); !st) return fail(path, st.error());
    DepthImageFile img;
    img.width = static_cast<std::uint32_t>(h.width);
    img.height = static_cast<std::uint32_t>(h.height);
    img.maxval = static_cast<std::uint32_t>(h.maxval);
    img.samples.resize(static_cast<std::size_t>(h.width * h.height));
    const auto* p = reinterpret_cast<const unsigned char*>(s.data() + h.pos);
    img.little_endian = pgm_little_endian(p, img.samples.size());
    if (Status st = decode_pgm_samples(p, img); !st) return fail(path, st.error());
    return img;
  } catch (const std::exception& e) {
    return fail(path, std::string("cannot read PGM: ") + e.what(), Errc::io);
  }
}

Result<DepthImageFile> read_depth_image(const std::string& path) {
  std::string ext = std::filesystem::path(path).extension().string();
  std::transform(ext.begin(), ext.end(), ext.begin(),
                 [](unsigned char c) { return static_cast<char>(std::tolower(c)); });
  if (ext == ".png") return read_depth_png(path);
  if (ext == ".pgm") return read_depth_pgm(path);
  return fail(path, "not a depth image (.png or .pgm)");
}

Status write_png_rgb(const std::string& path, std::uint32_t width, std::uint32_t height,
                     std::span<const std::uint8_t> rgb) {
  try {
    if (width == 0 || height == 0 || static_cast<std::uint64_t>(width) * height > kMaxImagePixels)
      return fail(path, "image size out of range");
    if (rgb.size() != static_cast<std::size_t>(width) * height * 3)
      return fail(path, "pixel buffer is not width * height * 3 bytes");
    std::string out;
    std::vector<png_bytep> rows(height);
    PngErrorState st{};
    if (!encode_png(out, width, height, rgb.data(), rows, st)) return fail(path, std::string("PNG: ") + st.message);
    if (Status s = detail::write_file_atomic(path, out); !s) return fail(path, s.error());
    return {};
  } catch (const std::exception& e) {
    return fail(path, std::string("cannot write PNG: ") + e.what(), Errc::io);
  }
}

}  // namespace sqpose::io
