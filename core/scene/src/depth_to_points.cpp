// SPDX-License-Identifier: BSD-3-Clause
// Depth image -> organised cloud (scene.hpp: depth_to_points), the intrinsics' check and
// their estimate from an organised cloud. Nothing here allocates.
#include "sqpose/core/scene/scene.hpp"

#include "scene_internal.hpp"
#include "sqpose/core/sensor/kinect_depth.hpp"
#include "sqpose/core/detail/kernel_clones.hpp"

#include <algorithm>
#include <array>
#include <cmath>

namespace sqpose::scene {
namespace {

/// kinect::fallback_depth_table with 0 (the frame's "no reading") for its NaNs.
const std::array<float, kinect::kRawDepthValues>& kinect_metres_or_zero() noexcept {
  static const std::array<float, kinect::kRawDepthValues> table = [] {
    std::array<float, kinect::kRawDepthValues> t = kinect::fallback_depth_table();
    for (float& z : t)
      if (std::isnan(z)) z = 0.0f;
    return t;
  }();
  return table;
}

using internal::kNaN;
using internal::validate_view;

/// One row of depth samples to points (xyz[0, 3 w)), branch-free so that it vectorises:
/// a reading outside [zlo, zhi] (or NaN) becomes a NaN point (NaN times anything is NaN).
template <typename Sample, typename ToZ>
[[gnu::always_inline]] inline void row_to_points(const Sample* s, int w, float cx, float ifx, float yv, float zlo,
                                                 float zhi, float* xyz, ToZ to_z) {
  for (int u = 0; u < w; ++u) {
    const float z0 = to_z(s[u]);
    const float z = (z0 >= zlo) & (z0 <= zhi) ? z0 : kNaN;
    xyz[3 * u] = z * (static_cast<float>(u) - cx) * ifx;
    xyz[3 * u + 1] = z * yv;
    xyz[3 * u + 2] = z;
  }
}

/// row_to_points in the kernel clones, for samples that are arithmetic to convert.
template <typename Sample, typename ToZ>
SQPOSE_KERNEL_CLONES void convert_row(const Sample* s, int w, float cx, float ifx, float yv, float zlo,
                                      float zhi, float* xyz, ToZ to_z) {
  row_to_points(s, w, cx, ifx, yv, zlo, zhi, xyz, to_z);
}

/// row_to_points for samples converted through a table: a lookup per pixel, which no
/// clone would vectorise, so none is made.
template <typename Sample, typename ToZ>
void convert_row_by_table(const Sample* s, int w, float cx, float ifx, float yv, float zlo, float zhi, float* xyz,
                          ToZ to_z) {
  row_to_points(s, w, cx, ifx, yv, zlo, zhi, xyz, to_z);
}

/// Fills ws.points from any sample type; `to_z` maps a sample to metres (<= 0 or NaN:
/// no reading).
template <bool kByTable = false, typename Sample, typename ToZ>
Result<OrganisedCloud> convert(std::span<const Sample> s, int w, int h, const Intrinsics& k,
                               const SceneOptions& o, SceneWorkspace& ws, ToZ to_z) {
  if (w <= 0 || h <= 0) return unexpected(Errc::invalid_argument, "empty depth image");
  const std::size_t n = static_cast<std::size_t>(w) * static_cast<std::size_t>(h);
  if (n > capacity::kMaxFramePixels)
    return unexpected(Errc::capacity_exceeded, "depth image larger than kMaxFramePixels");
  if (s.size() != n) return unexpected(Errc::invalid_argument, "sample count is not width * height");
  if (Status st = validate(k, w, h); !st) return unexpected(st.error());
  const float ifx = static_cast<float>(1.0 / k.fx), ify = static_cast<float>(1.0 / k.fy);
  const float cx = static_cast<float>(k.cx), cy = static_cast<float>(k.cy);
  const float zlo = static_cast<float>(o.min_depth), zhi = static_cast<float>(o.max_depth);
  for (int v = 0; v < h; ++v) {
    const float yv = (static_cast<float>(v) - cy) * ify;
    const std::size_t row = static_cast<std::size_t>(v) * static_cast<std::size_t>(w);
    if constexpr (kByTable)
      convert_row_by_table(s.data() + row, w, cx, ifx, yv, zlo, zhi, ws.points[row].data(), to_z);
    else
      convert_row(s.data() + row, w, cx, ifx, yv, zlo, zhi, ws.points[row].data(), to_z);
  }
  return OrganisedCloud{PointSpan(ws.points, n), w, h};
}

}  // namespace

Status validate(const Intrinsics& k, int width, int height) {
  auto ok_f = [](double f) { return std::isfinite(f) && f >= 10.0 && f <= 1e5; };
  if (!ok_f(k.fx) || !ok_f(k.fy))
    return Status(Errc::invalid_argument, "absurd intrinsics: fx, fy must be in [10, 100000] px");
  if (!std::isfinite(k.cx) || !std::isfinite(k.cy) || k.cx < -width || k.cx > 2.0 * width ||
      k.cy < -height || k.cy > 2.0 * height)
    return Status(Errc::invalid_argument, "absurd intrinsics: principal point far outside the image");
  return {};
}

Result<OrganisedCloud> depth_to_points(const DepthImage& image, const Intrinsics& k,
                                       const SceneOptions& options, SceneWorkspace& ws) {
  if (image.encoding == DepthEncoding::linear) {
    if (!(std::isfinite(image.metres_per_count) && image.metres_per_count > 0.0))
      return unexpected(Errc::invalid_argument, "metres_per_count must be > 0");
    const float scale = static_cast<float>(image.metres_per_count);
    return convert(image.samples, image.width, image.height, k, options, ws,
                   [scale](std::uint16_t s) { return static_cast<float>(s) * scale; });
  }
  // The product's one Kinect model (a file carries no unit's calibration), 0 = no reading.
  const std::array<float, kinect::kRawDepthValues>& metres = kinect_metres_or_zero();
  return convert<true>(image.samples, image.width, image.height, k, options, ws, [&metres](std::uint16_t d) {
    return metres[std::min<std::uint16_t>(d, kinect::kRawDepthInvalid)];
  });
}

Result<OrganisedCloud> depth_to_points(std::span<const float> depth_m, int width, int height,
                                       const Intrinsics& k, const SceneOptions& options,
                                       SceneWorkspace& ws) {
  return convert(depth_m, width, height, k, options, ws, [](float z) { return z; });
}

Result<Intrinsics> estimate_intrinsics(const OrganisedCloud& cloud) {
  SQPOSE_TRY(validate_view(cloud));
  // u = fx a + cx with a = x / z: ordinary least squares, likewise v.
  double su = 0, sa = 0, saa = 0, sau = 0, sv = 0, sb = 0, sbb = 0, sbv = 0;
  std::size_t m = 0;
  for (int v = 0; v < cloud.height; ++v)
    for (int u = 0; u < cloud.width; ++u) {
      const Vec3f& q = cloud.points[static_cast<std::size_t>(v) * static_cast<std::size_t>(cloud.width) + static_cast<std::size_t>(u)];
      if (!is_finite(q) || !(q.z() > 0.0f)) continue;
      const double a = double(q.x()) / q.z(), b = double(q.y()) / q.z();
      su += u;
      sa += a;
      saa += a * a;
      sau += a * u;
      sv += v;
      sb += b;
      sbb += b * b;
      sbv += b * v;
      ++m;
    }
  if (m < 100) return unexpected(Errc::too_few_points, "fewer than 100 valid pixels");
  const double dm = static_cast<double>(m);
  const double da = dm * saa - sa * sa, db = dm * sbb - sb * sb;
  if (!(da > 1e-12 * dm * dm) || !(db > 1e-12 * dm * dm))
    return unexpected(Errc::degenerate, "the pixels do not span the image");
  Intrinsics k;
  k.fx = (dm * sau - sa * su) / da;
  k.cx = (su - k.fx * sa) / dm;
  k.fy = (dm * sbv - sb * sv) / db;
  k.cy = (sv - k.fy * sb) / dm;
  if (Status st = validate(k, cloud.width, cloud.height); !st) return unexpected(st.error());
  return k;
}

}  // namespace sqpose::scene
