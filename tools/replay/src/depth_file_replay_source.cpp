// SPDX-License-Identifier: BSD-3-Clause
#include "sqpose/replay/depth_file_replay_source.hpp"

#include <sys/stat.h>

#include <algorithm>
#include <cctype>
#include <cmath>

#include "sqpose/hal/depth_convert.hpp"
#include "sqpose/hal/kinect_protocol.hpp"
#include "sqpose/io/cloud_io.hpp"
#include "sqpose/io/image_io.hpp"

namespace sqpose::replay {

using hal::DepthCalibration;
using hal::DepthFrame;
using hal::DepthIntrinsics;
using hal::kRawDepthInvalid;
using hal::MonoNs;

namespace {

enum class Kind : std::uint8_t { png, pgm, pcd, unknown };

Kind kind_of(const std::string& path) {
  const std::size_t dot = path.find_last_of('.');
  if (dot == std::string::npos) return Kind::unknown;
  std::string ext = path.substr(dot + 1);
  for (char& c : ext) c = static_cast<char>(std::tolower(static_cast<unsigned char>(c)));
  if (ext == "png") return Kind::png;
  if (ext == "pgm") return Kind::pgm;
  if (ext == "pcd") return Kind::pcd;
  return Kind::unknown;
}

// An error whose context is its whole message, naming the file.
Error file_error(Errc code, const char* detail, const std::string& message, int err = 0) {
  return Error{code, err, detail}.with_context(message);
}

// Checks a file's size against the ring's 640x480 frames.
Status check_size(std::uint32_t w, std::uint32_t h, const std::string& path) {
  if (w == hal::capacity::kDepthWidth && h == hal::capacity::kDepthHeight) return Status();
  const std::string size = std::to_string(w) + "x" + std::to_string(h);
  if (w > hal::capacity::kDepthWidth || h > hal::capacity::kDepthHeight) {
    return file_error(Errc::capacity_exceeded, "depth file larger than the ring's 640x480 frames",
                      path + ": " + size + " is larger than the ring's 640x480 frames");
  }
  return file_error(Errc::invalid_argument, "depth file smaller than 640x480",
                    path + ": " + size + " is smaller than 640x480 (frames are Kinect v1 size)");
}

// Least squares u = fx x/z + cx and v = fy y/z + cy over the finite points of an
// organised cloud. Nothing when too few points or no spread (e.g. a flat synthetic cloud
// with one column).
std::optional<DepthIntrinsics> fit_intrinsics(const io::Cloud& c) {
  double n = 0, sa = 0, saa = 0, su = 0, sau = 0, sb = 0, sbb = 0, sv = 0, sbv = 0;
  for (std::uint32_t v = 0; v < c.height; ++v) {
    for (std::uint32_t u = 0; u < c.width; ++u) {
      const Vec3f& p = c.points[std::size_t{v} * c.width + u];
      if (!is_finite(p) || !(p.z() > 0)) continue;
      const double a = double{p.x()} / p.z(), b = double{p.y()} / p.z();
      n += 1;
      sa += a, saa += a * a, su += u, sau += a * u;
      sb += b, sbb += b * b, sv += v, sbv += b * v;
    }
  }
  if (n < 100) return std::nullopt;
  const double da = n * saa - sa * sa, db = n * sbb - sb * sb;
  if (!(da > 1e-9 * n * n) || !(db > 1e-9 * n * n)) return std::nullopt;
  const double fx = (n * sau - sa * su) / da, fy = (n * sbv - sb * sv) / db;
  const double cx = (su - fx * sa) / n, cy = (sv - fy * sb) / n;
  if (!(fx > 0) || !(fy > 0) || !std::isfinite(cx) || !std::isfinite(cy)) return std::nullopt;
  return DepthIntrinsics{static_cast<float>(fx), static_cast<float>(fy), static_cast<float>(cx),
                         static_cast<float>(cy)};
}

}  // namespace

DepthFileReplaySource::DepthFileReplaySource(Options options, const hal::Clock& clock)
    : PlaybackSource(options.calibration ? *options.calibration : hal::kinect::fallback_calibration(), clock),
      options_(std::move(options)) {
  inverse_.reserve(hal::kRawDepthValues);
  for (std::size_t raw = 0; raw < hal::kRawDepthValues; ++raw) {
    const float z = calibration_.metres[raw];
    if (raw != kRawDepthInvalid && std::isfinite(z) && z > 0) {
      inverse_.emplace_back(z, static_cast<std::uint16_t>(raw));
    }
  }
  std::sort(inverse_.begin(), inverse_.end());
}

std::uint16_t DepthFileReplaySource::encode_metres(float z, std::size_t& out_of_range) const noexcept {
  if (!std::isfinite(z) || z <= 0) return kRawDepthInvalid;  // no reading
  if (inverse_.empty() || z < inverse_.front().first || z > inverse_.back().first) {
    ++out_of_range;
    return kRawDepthInvalid;
  }
  auto hi = std::lower_bound(inverse_.begin(), inverse_.end(), std::pair<float, std::uint16_t>(z, 0));
  if (hi == inverse_.begin()) return hi->second;
  auto lo = hi - 1;
  if (hi == inverse_.end() || z - lo->first <= hi->first - z) return lo->second;
  return hi->second;
}

Result<std::size_t> DepthFileReplaySource::read_file(const std::string& path,
                                                     std::span<std::uint16_t> out,
                                                     std::optional<DepthIntrinsics>* fitted) const {
  SQPOSE_ASSERT(out.size() == hal::capacity::kDepthPixels);
  std::size_t out_of_range = 0;
  struct stat st {};
  if (::stat(path.c_str(), &st) != 0) {
    const int err = errno;
    return unexpected(file_error(Errc::not_found, "depth file missing", path + ": no such file", err));
  }
  switch (kind_of(path)) {
    case Kind::png: {
      auto img = io::read_depth_png(path);
      if (!img)
        return unexpected(file_error(Errc::invalid_argument, "malformed depth PNG", std::string(img.error().context.view())));
      if (Status s = check_size(img->width, img->height, path); !s) return unexpected(s.error());
      const float to_m = static_cast<float>(1.0 / options_.png_units_per_metre);
      for (std::size_t i = 0; i < out.size(); ++i) {
        const std::uint16_t v = img->samples[i];
        out[i] = v == 0 ? kRawDepthInvalid : encode_metres(static_cast<float>(v) * to_m, out_of_range);
      }
      return out_of_range;
    }
    case Kind::pgm: {
      auto img = io::read_depth_pgm(path);
      if (!img)
        return unexpected(file_error(Errc::invalid_argument, "malformed depth PGM", std::string(img.error().context.view())));
      if (Status s = check_size(img->width, img->height, path); !s) return unexpected(s.error());
      for (std::size_t i = 0; i < out.size(); ++i) {
        const std::uint16_t v = img->samples[i];
        if (v > kRawDepthInvalid) {
          return unexpected(file_error(Errc::invalid_argument, "PGM holds values above 2047: not raw disparity",
                                       path + ": value " + std::to_string(v) + " at pixel " +
                                           std::to_string(i) + " is not raw Kinect disparity (0..2047)"));
        }
        out[i] = v;
      }
      return img->damaged_samples;  // read as 2047, no reading (io::read_depth_pgm)
    }
    case Kind::pcd: {
      auto cloud = io::read_pcd(path);
      if (!cloud)
        return unexpected(file_error(Errc::invalid_argument, "malformed PCD", std::string(cloud.error().context.view())));
      if (!cloud->organised()) {
        return unexpected(file_error(Errc::invalid_argument, "PCD is not an organised cloud",
                                     path + ": the cloud is not organised (HEIGHT 1): no pixel grid to replay"));
      }
      if (Status s = check_size(cloud->width, cloud->height, path); !s) return unexpected(s.error());
      for (std::size_t i = 0; i < out.size(); ++i) out[i] = encode_metres(cloud->points[i].z(), out_of_range);
      if (fitted) *fitted = fit_intrinsics(*cloud);
      return out_of_range;
    }
    case Kind::unknown: break;
  }
  return unexpected(file_error(Errc::invalid_argument, "unknown depth file extension",
                               path + ": unknown depth file type (expected .png, .pgm or .pcd)"));
}

Status DepthFileReplaySource::open() {
  opened_ = false;
  preloaded_.clear();
  preload_out_of_range_.clear();
  if (options_.files.empty()) {
    return file_error(Errc::invalid_argument, "no depth files to replay", "no depth files given");
  }
  if (!std::isfinite(options_.fps) || options_.fps < 0 || options_.fps > 1000) {
    return file_error(Errc::invalid_argument, "fps must be 0 (as fast as asked) or in (0, 1000]",
                      "fps " + std::to_string(options_.fps) + " is not 0 or in (0, 1000]");
  }
  if (!std::isfinite(options_.png_units_per_metre) || options_.png_units_per_metre <= 0) {
    return file_error(Errc::invalid_argument, "PNG units per metre must be positive", "bad png_units_per_metre");
  }
  period_ns_ = options_.fps > 0 ? std::llround(1e9 / options_.fps) : 0;
  for (const std::string& f : options_.files) {
    if (kind_of(f) == Kind::unknown) {
      return file_error(Errc::invalid_argument, "unknown depth file extension",
                        f + ": unknown depth file type (expected .png, .pgm or .pcd)");
    }
    struct stat st {};
    if (::stat(f.c_str(), &st) != 0) {
      const int e = errno;
      return file_error(Errc::not_found, "depth file missing", f + ": no such file", e);
    }
  }

  std::optional<DepthIntrinsics> fitted;
  const auto first_pcd = std::find_if(options_.files.begin(), options_.files.end(),
                                      [](const std::string& f) { return kind_of(f) == Kind::pcd; });
  const bool want_fit = !options_.intrinsics && first_pcd != options_.files.end();
  if (options_.loading == Loading::preload) {
    preloaded_.reserve(options_.files.size());
    for (const std::string& f : options_.files) {
      std::vector<std::uint16_t> frame(hal::capacity::kDepthPixels);
      auto r = read_file(f, frame, (want_fit && f == *first_pcd && !fitted) ? &fitted : nullptr);
      if (!r) return r.error();
      preloaded_.push_back(std::move(frame));
      preload_out_of_range_.push_back(static_cast<std::uint32_t>(*r));
    }
  } else if (want_fit) {
    std::vector<std::uint16_t> frame(hal::capacity::kDepthPixels);
    auto r = read_file(*first_pcd, frame, &fitted);
    if (!r) return r.error();
  }

  const DepthCalibration base = options_.calibration ? *options_.calibration : hal::kinect::fallback_calibration();
  if (options_.intrinsics) {
    calibration_.intrinsics = *options_.intrinsics;
    intrinsics_origin_ = IntrinsicsOrigin::caller;
  } else if (fitted) {
    calibration_.intrinsics = *fitted;
    intrinsics_origin_ = IntrinsicsOrigin::pcd_fit;
  } else {
    calibration_.intrinsics = base.intrinsics;
    intrinsics_origin_ = IntrinsicsOrigin::calibration;
  }
  opened_ = true;
  return Status();
}

Status DepthFileReplaySource::start() {
  if (!opened_) {
    Status s = open();
    if (!s.ok()) return s;
  }
  begin();
  next_ = 0;
  due_index_ = 0;
  return Status();
}

Result<DepthFrame> DepthFileReplaySource::next_frame(int timeout_ms) {
  if (Status s = check_playing("depth file list ended", "file replay not started"); !s) {
    return unexpected(s.error());
  }
  if (next_ >= options_.files.size()) {
    if (!options_.loop) return end("depth file list ended");
    next_ = 0;
  }
  const int slot = ring_.acquire();
  if (slot < 0) return unexpected(Errc::busy, kEverySlotHeld);
  if (period_ns_ > 0) {
    const MonoNs due = start_ns_ + static_cast<MonoNs>(due_index_) * period_ns_;
    if (Status s = wait_until(due, timeout_ms, "next depth file is not due yet"); !s) {
      ring_.abandon(slot);
      return unexpected(s.error());
    }
  }
  const std::size_t index = next_++;
  ++due_index_;
  std::span<std::uint16_t> px = ring_.pixels(slot);
  std::size_t out_of_range = 0;
  if (options_.loading == Loading::preload) {
    std::copy(preloaded_[index].begin(), preloaded_[index].end(), px.begin());
    out_of_range = preload_out_of_range_[index];
  } else {
    auto r = read_file(options_.files[index], px);
    if (!r) {
      ring_.abandon(slot);
      drop(1);
      return unexpected(r.error());
    }
    out_of_range = *r;
  }
  out_of_range_ += out_of_range;
  DepthFrame meta;
  meta.host_ns = clock_.now_ns();
  meta.device_ticks = 1 + sequence() * hal::kinect::kDepthFramePeriodTicks;
  return deliver(slot, meta);
}

}  // namespace sqpose::replay
