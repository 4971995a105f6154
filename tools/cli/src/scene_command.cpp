// SPDX-License-Identifier: BSD-3-Clause
// `sqpose scene FILE [--intrinsics fx,fy,cx,cy] [--depth-scale N] [--png-out FILE.png]`:
// one depth frame (organised PCD, 16-bit depth PNG, raw Kinect PGM) -> the support plane
// and every object on it, fitted; one JSON object on stdout; optionally a picture.
#include "scene_command.hpp"

#include <algorithm>
#include <charconv>
#include <chrono>
#include <cmath>
#include <cstdio>
#include <memory>
#include <ostream>
#include <string>
#include <vector>

#include "json.hpp"
#include "sqpose/core/scene/scene.hpp"
#include "sqpose/io/cloud_io.hpp"
#include "sqpose/io/image_io.hpp"
#include "sqpose/synth/kinect.hpp"

namespace sqpose::cli {
namespace {

using Clock = std::chrono::steady_clock;

double ms_since(Clock::time_point t0) {
  return std::chrono::duration<double, std::milli>(Clock::now() - t0).count();
}

std::string num(double v) {
  char buf[32];
  std::snprintf(buf, sizeof buf, "%.9g", v);
  return buf;
}

bool parse_number(std::string_view s, double& v) {
  const auto r = std::from_chars(s.data(), s.data() + s.size(), v);
  return r.ec == std::errc() && r.ptr == s.data() + s.size() && std::isfinite(v);
}

bool parse_intrinsics(std::string_view s, scene::Intrinsics& k) {
  double v[4];
  for (int i = 0; i < 4; ++i) {
    const std::size_t comma = s.find(',');
    const std::string_view part = i < 3 ? s.substr(0, comma) : s;
    if ((i < 3 && comma == std::string_view::npos) || !parse_number(part, v[i])) return false;
    if (i < 3) s.remove_prefix(comma + 1);
  }
  k = {v[0], v[1], v[2], v[3]};
  return true;
}

bool ends_with_ci(const std::string& s, const char* ext) {
  const std::size_t n = std::char_traits<char>::length(ext);
  if (s.size() < n) return false;
  for (std::size_t i = 0; i < n; ++i)
    if (std::tolower(static_cast<unsigned char>(s[s.size() - n + i])) != ext[i]) return false;
  return true;
}

/// A distinct, saturated colour per object index (golden-angle hues).
void object_colour(std::size_t k, std::uint8_t rgb[3]) {
  const double h = std::fmod(0.13 + 0.618033988749895 * static_cast<double>(k), 1.0) * 6.0;
  const double x = 1.0 - std::abs(std::fmod(h, 2.0) - 1.0);
  double r = 0, g = 0, b = 0;
  switch (static_cast<int>(h)) {
    case 0: r = 1; g = x; break;
    case 1: r = x; g = 1; break;
    case 2: g = 1; b = x; break;
    case 3: g = x; b = 1; break;
    case 4: r = x; b = 1; break;
    default: r = 1; b = x; break;
  }
  rgb[0] = static_cast<std::uint8_t>(40 + 215 * r);
  rgb[1] = static_cast<std::uint8_t>(40 + 215 * g);
  rgb[2] = static_cast<std::uint8_t>(40 + 215 * b);
}

/// The picture: depth as grey (near bright), the plane tinted blue, each object's pixels
/// in its colour over the grey, each fitted superquadric's projected silhouette outline
/// as a white line (ray-cast against the fitted solid).
std::vector<std::uint8_t> draw(const scene::OrganisedCloud& cloud, const scene::SceneWorkspace& ws,
                               const scene::SceneResult& res, const scene::Intrinsics& k) {
  const int w = cloud.width, h = cloud.height;
  const std::size_t n = cloud.points.size();
  std::vector<std::uint8_t> img(n * 3, 0);
  float zlo = 1e9f, zhi = 0.0f;
  for (std::size_t i = 0; i < n; ++i)
    if (ws.label[i] != scene::kLabelInvalid) {
      zlo = std::min(zlo, cloud.points[i].z());
      zhi = std::max(zhi, cloud.points[i].z());
    }
  const float span = std::max(1e-3f, zhi - zlo);
  for (std::size_t i = 0; i < n; ++i) {
    const std::int32_t l = ws.label[i];
    if (l == scene::kLabelInvalid) continue;
    const double g = 60.0 + 180.0 * (1.0 - (cloud.points[i].z() - zlo) / span);
    double rgb[3] = {g, g, g};
    if (l == scene::kLabelPlane) {
      rgb[0] *= 0.55;
      rgb[1] *= 0.7;
    } else if (l == scene::kLabelRejected) {
      rgb[1] *= 0.6;
      rgb[2] *= 0.6;
    } else if (l >= 0) {
      std::uint8_t c[3];
      object_colour(static_cast<std::size_t>(l), c);
      for (int j = 0; j < 3; ++j) rgb[j] = 0.35 * rgb[j] + 0.65 * c[j];
    }
    for (int j = 0; j < 3; ++j) img[3 * i + static_cast<std::size_t>(j)] = static_cast<std::uint8_t>(std::clamp(rgb[j], 0.0, 255.0));
  }
  // Silhouettes: cast each pixel's ray at the fitted solid (inside the projection of its
  // bounding sphere), then draw the border of the hit mask.
  std::vector<std::uint8_t> mask(n);
  for (std::size_t o = 0; o < res.objects.size(); ++o) {
    const scene::SceneObject& obj = res.objects[o];
    if (!obj.fitted) continue;
    const Superquadric& sq = obj.fit.superquadric;
    const double radius = sq.a.norm();
    if (!(sq.t.z() > radius + 0.05)) continue;  // reaches behind the camera: no outline
    std::fill(mask.begin(), mask.end(), 0);
    const double ru = k.fx * radius / (sq.t.z() - radius), rv = k.fy * radius / (sq.t.z() - radius);
    const double uc = k.fx * sq.t.x() / sq.t.z() + k.cx, vc = k.fy * sq.t.y() / sq.t.z() + k.cy;
    const int u0 = std::max(0, static_cast<int>(uc - ru)), u1 = std::min(w - 1, static_cast<int>(uc + ru));
    const int v0 = std::max(0, static_cast<int>(vc - rv)), v1 = std::min(h - 1, static_cast<int>(vc + rv));
    for (int v = v0; v <= v1; ++v)
      for (int u = u0; u <= u1; ++u) {
        const Vec3d dir = Vec3d((u - k.cx) / k.fx, (v - k.cy) / k.fy, 1.0).normalized();
        if (synth::intersect(sq, Vec3d::Zero(), dir, 0.0, 100.0))
          mask[static_cast<std::size_t>(v) * static_cast<std::size_t>(w) + static_cast<std::size_t>(u)] = 1;
      }
    std::uint8_t c[3];
    object_colour(o, c);
    for (int v = v0; v <= v1; ++v)
      for (int u = u0; u <= u1; ++u) {
        const std::size_t i = static_cast<std::size_t>(v) * static_cast<std::size_t>(w) + static_cast<std::size_t>(u);
        if (!mask[i]) continue;
        const bool border = u == 0 || v == 0 || u == w - 1 || v == h - 1 || !mask[i - 1] || !mask[i + 1] ||
                            !mask[i - static_cast<std::size_t>(w)] || !mask[i + static_cast<std::size_t>(w)];
        if (!border) continue;
        for (int j = 0; j < 3; ++j) img[3 * i + static_cast<std::size_t>(j)] = 255;  // a white line ...
        if (u + 1 < w)  // ... with the object's colour beside it
          for (int j = 0; j < 3; ++j) img[3 * (i + 1) + static_cast<std::size_t>(j)] = c[j];
      }
  }
  return img;
}

/// What the command line asks of `sqpose scene` besides the file.
struct SceneFlags {
  scene::Intrinsics k;
  bool have_k = false;
  double depth_scale = 0.0;  ///< counts per metre; 0 = decide from the data
  std::string png_out;
};

/// Reads the flags; false (the usage error printed) on a bad one.
bool parse_scene_flags(const std::vector<std::pair<std::string_view, std::string_view>>& flags,
                       SceneFlags& f, std::ostream& err) {
  for (const auto& [flag, value] : flags) {
    if (flag == "--intrinsics") {
      if (!parse_intrinsics(value, f.k)) {
        err << "sqpose scene: --intrinsics needs fx,fy,cx,cy (four numbers)\n";
        return false;
      }
      f.have_k = true;
    } else if (flag == "--depth-scale") {
      if (!parse_number(value, f.depth_scale) || f.depth_scale <= 0) {
        err << "sqpose scene: --depth-scale must be a positive number (counts per metre)\n";
        return false;
      }
    } else if (flag == "--png-out") {
      f.png_out = std::string(value);
    } else {
      err << "sqpose scene: unknown option " << flag << "\n";
      return false;
    }
  }
  return true;
}

/// The file the frame was read from (the organised cloud points into one of them).
struct FrameFile {
  io::Cloud cloud;
  io::DepthImageFile image;
};

/// Counts per metre of a linear depth image: millimetres unless the median reading
/// would lie beyond 6 m, then TUM's x5000.
double linear_depth_scale(const io::DepthImageFile& image) {
  std::vector<std::uint16_t> nz;
  for (std::uint16_t s : image.samples)
    if (s) nz.push_back(s);
  double depth_scale = 1000.0;
  if (!nz.empty()) {
    std::nth_element(nz.begin(), nz.begin() + static_cast<std::ptrdiff_t>(nz.size() / 2), nz.end());
    if (nz[nz.size() / 2] > 6000) depth_scale = 5000.0;
  }
  return depth_scale;
}

/// A 16-bit depth PNG or raw Kinect PGM as points (in ws), with the intrinsics the flags
/// give or the camera's; 0, or the exit code with the message printed.
int load_depth_image(const std::string& path, SceneFlags& f, const scene::SceneOptions& opt,
                     scene::SceneWorkspace& ws, FrameFile& file, scene::OrganisedCloud& cloud,
                     std::ostream& err) {
  auto r = io::read_depth_image(path);
  if (!r) {
    err << "sqpose scene: " << message(r.error()).view() << "\n";
    return 1;
  }
  file.image = std::move(*r);
  const io::DepthImageFile& image = file.image;
  // Intrinsics the caller gave are a usage error when absurd (exit 2), whatever the file.
  if (f.have_k) {
    if (Status s = scene::validate(f.k, static_cast<int>(image.width), static_cast<int>(image.height)); !s) {
      err << "sqpose scene: --intrinsics: " << s.detail() << "\n";
      return 2;
    }
  }
  if (image.damaged_samples > 0)
    err << "sqpose scene: " << path << ": " << image.damaged_samples
        << (image.damaged_samples == 1 ? " sample" : " samples") << " beyond the Kinect's 11 bits, read as no reading\n";
  scene::DepthImage di{image.samples, static_cast<int>(image.width), static_cast<int>(image.height)};
  const bool pgm = ends_with_ci(path, ".pgm");
  const double sx = image.width / 640.0, sy = image.height / 480.0;
  if (pgm && *std::max_element(image.samples.begin(), image.samples.end()) <= 2047) {
    // Raw Kinect v1 disparity (libfreenect / NYU); the NYU depth camera's intrinsics.
    di.encoding = scene::DepthEncoding::kinect_disparity;
    if (!f.have_k) f.k = {582.624 * sx, 582.691 * sy, 313.045 * sx, 238.444 * sy};
  } else {
    if (f.depth_scale == 0.0) f.depth_scale = linear_depth_scale(image);
    di.metres_per_count = 1.0 / f.depth_scale;
    if (!f.have_k) f.k = {525.0 * sx, 525.0 * sy, 319.5 * sx, 239.5 * sy};
  }
  auto c = scene::depth_to_points(di, f.k, opt, ws);
  if (!c) {
    err << "sqpose scene: " << path << ": " << to_string(c.error().code) << ": " << c.error().detail << "\n";
    return 1;
  }
  cloud = *c;
  return 0;
}

/// An organised PCD (or PLY) as the frame, with the intrinsics the flags give or, for the
/// picture only, estimated from the points; 0, or the exit code with the message printed.
int load_cloud_file(const std::string& path, SceneFlags& f, FrameFile& file, scene::OrganisedCloud& cloud,
                    std::ostream& err) {
  auto r = io::read_cloud(path);
  if (!r) {
    err << "sqpose scene: " << message(r.error()).view() << "\n";
    return 1;
  }
  file.cloud = std::move(*r);
  if (!file.cloud.organised()) {
    err << "sqpose scene: " << path << ": not an organised cloud (HEIGHT 1): a scene needs the image grid\n";
    return 1;
  }
  cloud = {file.cloud.points, static_cast<int>(file.cloud.width), static_cast<int>(file.cloud.height)};
  if (f.have_k) {
    if (Status s = scene::validate(f.k, cloud.width, cloud.height); !s) {
      err << "sqpose scene: --intrinsics: " << s.detail() << "\n";
      return 2;
    }
  } else if (auto est = scene::estimate_intrinsics(cloud)) {
    f.k = *est;  // only for the picture: the pipeline works on the points
  }
  return 0;
}

/// The stages one by one (as analyse_scene runs them), timing each object's fit into
/// fit_ms; 0, or 1 with the message printed.
int run_stages(const std::string& path, const scene::OrganisedCloud& cloud, const scene::SceneOptions& opt,
               scene::SceneWorkspace& ws, scene::SceneResult& res, std::vector<double>& fit_ms,
               std::ostream& err) {
  res.reset();
  auto plane = scene::find_table_plane(cloud, opt, ws);
  for (std::size_t i = 0; i < cloud.points.size(); ++i) res.valid_points += ws.label[i] != scene::kLabelInvalid;
  if (plane) {
    res.has_plane = true;
    res.plane = *plane;
    if (Status s = scene::segment_objects(cloud, *plane, opt, ws, res); !s) {
      err << "sqpose scene: " << path << ": " << to_string(s.code()) << ": " << s.detail() << "\n";
      return 1;
    }
    for (std::size_t j = 0; j < res.objects.size(); ++j) {
      const auto tf = Clock::now();
      scene::fit_scene_object(cloud, *plane, opt, ws, res, j);
      fit_ms.push_back(ms_since(tf));
    }
  } else if (plane.error().code != Errc::not_found) {
    err << "sqpose scene: " << path << ": " << to_string(plane.error().code) << ": " << plane.error().detail << "\n";
    return 1;
  }
  scene::conclude(res);
  return 0;
}

/// The command's JSON: the plane, each fitted object, why nothing was found, the time.
std::string scene_json(const scene::SceneResult& res, const std::vector<double>& fit_ms, double total_ms) {
  std::string js = "{\"plane\":";
  if (res.has_plane) {
    js += "{\"normal\":[" + num(res.plane.n.x()) + "," + num(res.plane.n.y()) + "," + num(res.plane.n.z()) +
          "],\"d\":" + num(res.plane.d) + ",\"inliers\":" + std::to_string(res.plane.inliers) + "}";
  } else {
    js += "null";
  }
  js += ",\"objects\":[";
  bool first = true;
  for (std::size_t o = 0; o < res.objects.size(); ++o) {
    const scene::SceneObject& obj = res.objects[o];
    if (!obj.fitted) continue;
    std::string f = fit_json(obj.fit, "multiscale", fit_ms[o]);
    f.pop_back();  // the closing brace: the scene adds the cluster's fields
    js += (first ? "" : ",") + f + ",\"points\":" + std::to_string(obj.points + obj.part_points) + ",\"pixel_bbox\":[" +
          std::to_string(obj.u0) + "," + std::to_string(obj.v0) + "," + std::to_string(obj.u1) + "," +
          std::to_string(obj.v1) + "]}";
    first = false;
  }
  js += "]";
  if (res.outcome != scene::SceneOutcome::objects_found) {
    std::string reason = scene::to_string(res.outcome);
    if (res.outcome == scene::SceneOutcome::nothing_on_plane) {
      reason += " (" + std::to_string(res.clusters) + " clusters: " + std::to_string(res.rejected_small) +
                " too small, " + std::to_string(res.rejected_large) + " too large, " +
                std::to_string(res.rejected_unsupported) + " not over the plane, " +
                std::to_string(res.objects.size()) + " fits failed)";
    }
    js += ",\"reason\":\"" + reason + "\"";
  }
  js += ",\"time_ms\":" + num(total_ms) + "}";
  return js;
}

}  // namespace

int cmd_scene(const std::vector<std::string_view>& positional,
              const std::vector<std::pair<std::string_view, std::string_view>>& flags,
              std::ostream& out, std::ostream& err) {
  if (positional.size() != 1) {
    err << "sqpose scene: expected exactly one FILE (.pcd organised cloud, .png 16-bit depth, .pgm raw Kinect)\n";
    return 2;
  }
  SceneFlags f;
  if (!parse_scene_flags(flags, f, err)) return 2;
  const std::string path(positional[0]);
  auto ws = std::make_unique<scene::SceneWorkspace>();
  scene::SceneOptions opt;
  scene::OrganisedCloud cloud;
  FrameFile file;
  const bool image = ends_with_ci(path, ".png") || ends_with_ci(path, ".pgm");
  if (int rc = image ? load_depth_image(path, f, opt, *ws, file, cloud, err) : load_cloud_file(path, f, file, cloud, err))
    return rc;

  const auto t0 = Clock::now();
  scene::SceneResult res;
  std::vector<double> fit_ms;
  if (int rc = run_stages(path, cloud, opt, *ws, res, fit_ms, err)) return rc;
  const std::string js = scene_json(res, fit_ms, ms_since(t0));

  if (!f.png_out.empty()) {
    const std::vector<std::uint8_t> img = draw(cloud, *ws, res, f.k);
    if (Status s = io::write_png_rgb(f.png_out, static_cast<std::uint32_t>(cloud.width),
                                     static_cast<std::uint32_t>(cloud.height), img);
        !s) {
      err << "sqpose scene: " << s.message().view() << "\n";
      return 1;
    }
  }
  out << js << "\n";
  return 0;
}

}  // namespace sqpose::cli
