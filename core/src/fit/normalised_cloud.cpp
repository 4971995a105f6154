// SPDX-License-Identifier: BSD-3-Clause
// The normalised cloud (normalised_cloud.hpp).
#include "normalised_cloud.hpp"

#include <algorithm>
#include <cmath>
#include <cstdint>
#include <cstring>

#include "sqpose/core/detail/kernel_clones.hpp"

namespace sqpose::fit {
namespace {

static_assert(sizeof(Vec3f) == 3 * sizeof(float), "a PointSpan is read as packed x y z floats");

/// The box of n packed points (x y z x y z ...) and whether they are all finite, over
/// 24 float lanes (8 points): one pass that vectorises.
SQPOSE_KERNEL_CLONES
bool packed_box(const float* __restrict f, std::size_t n, float (&lo)[3], float (&hi)[3]) {
  constexpr int W = 24;
  float l[W], h[W];
  std::uint32_t bad[W] = {};
  for (int k = 0; k < W; ++k) {
    l[k] = INFINITY;
    h[k] = -INFINITY;
  }
  const std::size_t m = 3 * n;
  std::size_t i = 0;
  for (; i + W <= m; i += W)
    for (int k = 0; k < W; ++k) {
      const float v = f[i + k];
      std::uint32_t bits;
      std::memcpy(&bits, &v, sizeof bits);
      bad[k] |= static_cast<std::uint32_t>((bits & 0x7f800000u) == 0x7f800000u);
      l[k] = std::min(l[k], v);
      h[k] = std::max(h[k], v);
    }
  for (int k = 0; k < 3; ++k) {
    lo[k] = INFINITY;
    hi[k] = -INFINITY;
  }
  bool finite = true;
  for (int k = 0; k < W; ++k) {
    finite = finite && bad[k] == 0;
    lo[k % 3] = std::min(lo[k % 3], l[k]);
    hi[k % 3] = std::max(hi[k % 3], h[k]);
  }
  for (; i < m; ++i) {
    finite = finite && std::isfinite(f[i]);
    lo[i % 3] = std::min(lo[i % 3], f[i]);
    hi[i % 3] = std::max(hi[i % 3], f[i]);
  }
  return finite;
}

/// Fills the workspace's SoA arrays with (p - offset) * inv from packed points.
SQPOSE_KERNEL_CLONES
void unpack_normalised(const float* __restrict f, std::size_t n, const float (&offset)[3], float inv,
                       float* __restrict x, float* __restrict y, float* __restrict z) {
  for (std::size_t i = 0; i < n; ++i) {
    x[i] = (f[3 * i] - offset[0]) * inv;
    y[i] = (f[3 * i + 1] - offset[1]) * inv;
    z[i] = (f[3 * i + 2] - offset[2]) * inv;
  }
}

}  // namespace

Status load_cloud(PointSpan cloud, FitWorkspace& ws, std::size_t& finite) {
  if (cloud.size() > capacity::kMaxCloudPoints)
    return Status(Errc::capacity_exceeded, "cloud has more points than capacity::kMaxCloudPoints");
  const float* packed = cloud.empty() ? nullptr : cloud.data()->data();
  float lo[3], hi[3];
  std::size_t n = cloud.size();
  if (!packed_box(packed, n, lo, hi)) {
    // Some points are not finite: compact the finite ones (scalar), then normalise them
    // in place below.
    for (int k = 0; k < 3; ++k) {
      lo[k] = INFINITY;
      hi[k] = -INFINITY;
    }
    n = 0;
    for (const Vec3f& p : cloud) {
      if (!is_finite(p)) continue;
      ws.cloud.x[n] = p.x();
      ws.cloud.y[n] = p.y();
      ws.cloud.z[n] = p.z();
      for (int k = 0; k < 3; ++k) {
        lo[k] = std::min(lo[k], p[k]);
        hi[k] = std::max(hi[k], p[k]);
      }
      ++n;
    }
    packed = nullptr;
  }
  finite = ws.cloud.n = n;
  if (n < static_cast<std::size_t>(kParams))
    return Status(Errc::too_few_points, n == 0 ? "cloud has no finite point"
                                               : "fewer finite points than the 11 parameters");
  // The offset is rounded to float and kept exactly: p - offset is then nearly exact
  // (Sterbenz) even for far-away clouds, and the fit's pose maps back with the same value.
  float off[3];
  float half = 0.0f;
  for (int k = 0; k < 3; ++k) {
    off[k] = static_cast<float>(0.5 * (static_cast<double>(lo[k]) + hi[k]));
    half = std::max(half, static_cast<float>(0.5 * (static_cast<double>(hi[k]) - lo[k])));
  }
  if (!(half > 0.0f) || !std::isfinite(half)) return Status(Errc::degenerate, "all points coincide");
  ws.offset = Vec3d(off[0], off[1], off[2]);
  ws.scale = half;
  const float inv = 1.0f / half;
  if (packed != nullptr) {
    unpack_normalised(packed, n, off, inv, ws.cloud.x, ws.cloud.y, ws.cloud.z);
  } else {
    for (std::size_t i = 0; i < n; ++i) {
      ws.cloud.x[i] = (ws.cloud.x[i] - off[0]) * inv;
      ws.cloud.y[i] = (ws.cloud.y[i] - off[1]) * inv;
      ws.cloud.z[i] = (ws.cloud.z[i] - off[2]) * inv;
    }
  }
  // The same float operations map the box (they are monotonic), so it bounds every
  // normalised point exactly.
  for (int k = 0; k < 3; ++k) {
    ws.box_lo[k] = (lo[k] - off[k]) * inv;
    ws.box_hi[k] = (hi[k] - off[k]) * inv;
  }
  return {};
}

FitResult finish(const Vector& x, const FitWorkspace& ws) {
  FitResult r;
  Superquadric sq = unpack_superquadric(x);
  sq.a *= ws.scale;
  sq.t = sq.t * ws.scale + ws.offset;
  r.superquadric = sq;
  return r;
}

}  // namespace sqpose::fit
