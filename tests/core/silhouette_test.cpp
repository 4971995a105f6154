// SPDX-License-Identifier: BSD-3-Clause
#include "sqpose/core/fit/silhouette.hpp"

#include "silhouette_internal.hpp"

#include <gtest/gtest.h>

#include <algorithm>
#include <cmath>
#include <cstdint>
#include <limits>
#include <memory>
#include <random>
#include <vector>

namespace sqpose {
namespace {

/// A 60 x 40 pixel rectangle of points 1 m from a 575 px camera, one point a pixel, as
/// three coordinate arrays (offset 0, scale 1).
struct Patch {
  std::vector<float> x, y, z;
  void add(double u, double v, double depth) {
    x.push_back(static_cast<float>(u * depth));
    y.push_back(static_cast<float>(v * depth));
    z.push_back(static_cast<float>(depth));
  }
};

Patch rectangle() {
  Patch p;
  for (int i = 0; i < 60; ++i)
    for (int j = 0; j < 40; ++j) p.add(i / 575.0, j / 575.0, 1.0);
  return p;
}

// The textbook two-pass (1, sqrt 2) chamfer scan, one cell after another: the reference
// for the field's row-at-a-time version (whose in-row terms come by doubling).
std::vector<float> serial_chamfer(const std::vector<std::uint8_t>& mask) {
  constexpr int n = SilhouetteField::kSide;
  constexpr float kDiag = 1.41421356f;
  std::vector<float> d(mask.size());
  for (std::size_t i = 0; i < mask.size(); ++i) d[i] = mask[i] ? 0.0f : 1e6f;
  auto at = [&](int u, int v) -> float& { return d[static_cast<std::size_t>(v * n + u)]; };
  for (int v = 0; v < n; ++v)
    for (int u = 0; u < n; ++u) {
      float& c = at(u, v);
      if (u > 0) c = std::min(c, at(u - 1, v) + 1.0f);
      if (v > 0) {
        c = std::min(c, at(u, v - 1) + 1.0f);
        if (u > 0) c = std::min(c, at(u - 1, v - 1) + kDiag);
        if (u + 1 < n) c = std::min(c, at(u + 1, v - 1) + kDiag);
      }
    }
  for (int v = n - 1; v >= 0; --v)
    for (int u = n - 1; u >= 0; --u) {
      float& c = at(u, v);
      if (u + 1 < n) c = std::min(c, at(u + 1, v) + 1.0f);
      if (v + 1 < n) {
        c = std::min(c, at(u, v + 1) + 1.0f);
        if (u + 1 < n) c = std::min(c, at(u + 1, v + 1) + kDiag);
        if (u > 0) c = std::min(c, at(u - 1, v + 1) + kDiag);
      }
    }
  return d;
}

TEST(Silhouette, ChamferFieldMatchesTheSerialScan) {
  constexpr int n = SilhouetteField::kSide;
  constexpr std::size_t cells = static_cast<std::size_t>(n) * n;
  std::mt19937 g(11);
  std::vector<std::vector<std::uint8_t>> masks;
  masks.emplace_back(cells, 0);  // empty: every cell unreached
  masks.emplace_back(cells, 1);  // full: zero everywhere
  for (int corner : {0, n - 1}) {  // one cell in a corner: the distance crosses the grid
    std::vector<std::uint8_t> m(cells, 0);
    m[static_cast<std::size_t>(corner * n + corner)] = 1;
    masks.push_back(m);
  }
  for (double density : {0.0005, 0.01, 0.2}) {  // scattered cells
    std::bernoulli_distribution on(density);
    std::vector<std::uint8_t> m(cells);
    for (auto& c : m) c = on(g) ? 1 : 0;
    masks.push_back(m);
  }
  {  // a blob with a hole and a thin diagonal line, as silhouettes look
    std::vector<std::uint8_t> m(cells, 0);
    for (int v = 0; v < n; ++v)
      for (int u = 0; u < n; ++u) {
        const double r = std::hypot(u - 70.0, v - 50.0);
        m[static_cast<std::size_t>(v * n + u)] = (r < 30.0 && r > 8.0) || (u == v && u > 90) ? 1 : 0;
      }
    masks.push_back(m);
  }
  std::vector<float> dist(cells);
  for (std::size_t k = 0; k < masks.size(); ++k) {
    SCOPED_TRACE(k);
    std::fill(dist.begin(), dist.end(), -1.0f);
    internal::chamfer_field(masks[k].data(), dist.data());
    const std::vector<float> want = serial_chamfer(masks[k]);
    int differ = 0;
    float worst = 0.0f;
    for (std::size_t i = 0; i < cells; ++i) {
      // The same minimum over the same paths, rounded once per doubling pass instead of
      // once per cell (d + 1 + 1 against d + 2): at most a few ulps apart (measured: the
      // same bits on every one of these masks).
      const float err = std::abs(dist[i] - want[i]);
      worst = std::max(worst, err);
      if (!(err <= 4.0f * std::numeric_limits<float>::epsilon() * std::max(1.0f, want[i]))) ++differ;
    }
    EXPECT_EQ(differ, 0) << "worst difference " << worst;
    if (k == 0) EXPECT_EQ(dist[0], 1e6f);
    if (k == 1) EXPECT_EQ(*std::max_element(dist.begin(), dist.end()), 0.0f);
  }
}

TEST(Silhouette, WindowMinIsTheLeastOverEachCellsWindow) {
  // Against the direct definition: each cell the least of the cells within r of it (in
  // each direction) that lie in the grid. Sparse finite depths among +inf cells, as the
  // rasterised nearest depths are, and a dense field.
  constexpr int n = SilhouetteField::kSide;
  constexpr std::size_t cells = static_cast<std::size_t>(n) * n;
  std::mt19937 g(5);
  std::uniform_real_distribution<float> depth(0.3f, 4.0f);
  for (double density : {0.0, 0.002, 0.05, 1.0}) {
    std::bernoulli_distribution on(density);
    std::vector<float> field(cells);
    for (auto& c : field) c = on(g) ? depth(g) : std::numeric_limits<float>::infinity();
    for (int r : {0, 1, 3, 8, n - 1, n + 5, -2}) {
      SCOPED_TRACE(testing::Message() << "density " << density << " r " << r);
      const int rc = std::clamp(r, 0, n);
      std::vector<float> want(cells);
      if (rc >= n - 1)  // every window covers the grid
        std::fill(want.begin(), want.end(), *std::min_element(field.begin(), field.end()));
      else
        for (int v = 0; v < n; ++v)
          for (int u = 0; u < n; ++u) {
            float m = std::numeric_limits<float>::infinity();
            for (int vv = std::max(0, v - rc); vv <= std::min(n - 1, v + rc); ++vv)
              for (int uu = std::max(0, u - rc); uu <= std::min(n - 1, u + rc); ++uu)
                m = std::min(m, field[static_cast<std::size_t>(vv * n + uu)]);
            want[static_cast<std::size_t>(v * n + u)] = m;
          }
      std::vector<float> got = field, scratch(cells, -1.0f);
      internal::window_min_field(got.data(), scratch.data(), r);
      int differ = 0;
      for (std::size_t i = 0; i < cells; ++i) differ += got[i] != want[i];
      EXPECT_EQ(differ, 0);
    }
  }
}

TEST(Silhouette, ZeroInsideGrowingOutsideWithAGradientThatPointsOut) {
  auto f = std::make_unique<SilhouetteField>();
  Patch p = rectangle();
  ASSERT_TRUE(f->build(p.x.data(), p.y.data(), p.z.data(), p.x.size(), Vec3d::Zero(), 1.0));
  EXPECT_NEAR(f->depth(), 1.0, 1e-6);
  double du = 0, dv = 0;
  EXPECT_EQ(f->distance(30 / 575.0, 20 / 575.0, du, dv), 0.0);  // the middle
  // 20 px right of the right edge: about 20 px at 1 m (the dilation takes ~1 px).
  const double d20 = f->distance(79 / 575.0, 20 / 575.0, du, dv);
  EXPECT_NEAR(d20, 19.0 / 575.0, 2.5 / 575.0);
  EXPECT_GT(du, 0.0);
  EXPECT_NEAR(dv, 0.0, 0.2);
  // Far beyond the grid it keeps growing.
  EXPECT_GT(f->distance(1.0, 20 / 575.0, du, dv), 0.8);
  EXPECT_GT(du, 0.0);
}

// Free space in front: the least depth of the points around a direction (within about one
// point spacing), +inf where none is near, beyond the grid and on an unbuilt field.
TEST(Silhouette, NearestDepthIsTheLeastDepthAroundADirection) {
  auto f = std::make_unique<SilhouetteField>();
  EXPECT_EQ(f->nearest_depth(0.0, 0.0), std::numeric_limits<float>::infinity());  // unbuilt
  Patch p;
  for (int i = 0; i < 60; ++i)
    for (int j = 0; j < 40; ++j) p.add(i / 575.0, j / 575.0, i >= 20 && i < 30 && j >= 10 && j < 20 ? 0.9 : 1.0);
  ASSERT_TRUE(f->build(p.x.data(), p.y.data(), p.z.data(), p.x.size(), Vec3d::Zero(), 1.0));
  EXPECT_EQ(f->nearest_depth(25 / 575.0, 15 / 575.0), std::numeric_limits<float>::infinity());  // not asked for
  ASSERT_TRUE(f->build(p.x.data(), p.y.data(), p.z.data(), p.x.size(), Vec3d::Zero(), 1.0, {}, true));
  EXPECT_FLOAT_EQ(f->nearest_depth(25 / 575.0, 15 / 575.0), 0.9f);  // inside the nearer patch
  EXPECT_FLOAT_EQ(f->nearest_depth(45 / 575.0, 30 / 575.0), 1.0f);  // the rest
  EXPECT_FLOAT_EQ(f->nearest_depth(30 / 575.0, 15 / 575.0), 0.9f);  // a pixel beside it: the window's least
  EXPECT_FLOAT_EQ(f->nearest_depth(33 / 575.0, 15 / 575.0), 1.0f);  // four pixels beside it
  EXPECT_EQ(f->nearest_depth(68 / 575.0, 20 / 575.0), std::numeric_limits<float>::infinity());  // in the grid, no point near
  EXPECT_EQ(f->nearest_depth(2.0, 0.0), std::numeric_limits<float>::infinity());  // beyond the grid
  EXPECT_EQ(f->nearest_depth(std::nan(""), 0.0), std::numeric_limits<float>::infinity());
}

// Directions where something stood in front (a neighbour hiding the object) count as
// inside: the object may continue behind the occluder. Elsewhere the field is unchanged.
TEST(Silhouette, OccludedDirectionsCountAsInside) {
  auto plain = std::make_unique<SilhouetteField>();
  auto occl = std::make_unique<SilhouetteField>();
  Patch p = rectangle();
  ASSERT_TRUE(plain->build(p.x.data(), p.y.data(), p.z.data(), p.x.size(), Vec3d::Zero(), 1.0));
  // An occluder covering pixels 60..74 right of the rectangle, rows 0..39, one direction a
  // pixel; and garbage that must be ignored (NaN, far outside the grid).
  std::vector<float> ou, ov;
  for (int i = 60; i < 75; ++i)
    for (int j = 0; j < 40; ++j) {
      ou.push_back(static_cast<float>(i / 575.0));
      ov.push_back(static_cast<float>(j / 575.0));
    }
  ou.push_back(std::numeric_limits<float>::quiet_NaN());
  ov.push_back(0.0f);
  ou.push_back(1e6f);
  ov.push_back(-1e6f);
  ASSERT_TRUE(occl->build(p.x.data(), p.y.data(), p.z.data(), p.x.size(), Vec3d::Zero(), 1.0,
                          OccludedDirections{ou.data(), ov.data(), ou.size()}));
  double du, dv;
  // Behind the occluder: outside the plain silhouette, inside the occluded one.
  EXPECT_GT(plain->distance(70 / 575.0, 20 / 575.0, du, dv), 5.0 / 575.0);
  EXPECT_EQ(occl->distance(70 / 575.0, 20 / 575.0, du, dv), 0.0);
  // Beyond it, the distance is measured from the occluder's edge (~pixel 75).
  EXPECT_NEAR(occl->distance(85 / 575.0, 20 / 575.0, du, dv), 10.0 / 575.0, 2.5 / 575.0);
  // On the other side nothing changed.
  for (double u : {-20.0, -10.0})
    EXPECT_EQ(occl->distance(u / 575.0, 20 / 575.0, du, dv), plain->distance(u / 575.0, 20 / 575.0, du, dv));
}

// One occluded direction clears its cell and the 8 around it, nothing further: the field
// is 0 within half a cell of it and grows beyond (the cell is 1.5 x 59 px / 128 wide here).
TEST(Silhouette, AnOccludedDirectionClearsItsCellAndItsNeighbours) {
  auto f = std::make_unique<SilhouetteField>();
  Patch p = rectangle();
  const float ou = static_cast<float>(70 / 575.0), ov = static_cast<float>(20 / 575.0);  // 10 px right
  ASSERT_TRUE(f->build(p.x.data(), p.y.data(), p.z.data(), p.x.size(), Vec3d::Zero(), 1.0,
                       OccludedDirections{&ou, &ov, 1}));
  const double cell = 1.5 * 59.0 / SilhouetteField::kSide / 575.0;  // the box spans 59 px
  double du, dv;
  EXPECT_EQ(f->distance(ou, ov, du, dv), 0.0);
  for (double s : {-0.45, 0.45}) {  // the 3 x 3 cells: the field there interpolates zeros
    EXPECT_EQ(f->distance(ou + s * cell, ov, du, dv), 0.0) << s;
    EXPECT_EQ(f->distance(ou, ov + s * cell, du, dv), 0.0) << s;
  }
  for (double s : {-3.5, 3.5}) {
    EXPECT_GT(f->distance(ou + s * cell, ov, du, dv), 0.5 * cell) << s;
    EXPECT_GT(f->distance(ou, ov + s * cell, du, dv), 0.5 * cell) << s;
  }
}

// The batch call gives every direction exactly what the single one does: inside, at the
// edge, outside, on the grid's border and beyond it; and zeros from a field not built.
// Both share one formula (its equality with the branchy one it replaced was checked on
// every real frame's scene fit); independently of it, the gradient it returns is the
// derivative of the distance (central differences, away from the cells' kinks).
TEST(Silhouette, ABatchOfDirectionsGetsExactlyTheSingleDistances) {
  auto f = std::make_unique<SilhouetteField>();
  Patch p = rectangle();
  ASSERT_TRUE(f->build(p.x.data(), p.y.data(), p.z.data(), p.x.size(), Vec3d::Zero(), 1.0));
  std::mt19937 rng(7);
  std::uniform_real_distribution<double> near(-60 / 575.0, 120 / 575.0), far(-2.0, 2.0);
  std::vector<double> u, v;
  for (int i = 0; i < 500; ++i) {
    const bool beyond = i % 5 == 0;
    u.push_back(beyond ? far(rng) : near(rng));
    v.push_back(beyond ? far(rng) : near(rng));
  }
  u.push_back(30 / 575.0);  // exactly inside
  v.push_back(20 / 575.0);
  const std::size_t n = u.size();
  std::vector<double> d(n), gu(n), gv(n);
  f->distances(u.data(), v.data(), n, d.data(), gu.data(), gv.data());
  int outside = 0, inside = 0;
  for (std::size_t i = 0; i < n; ++i) {
    double du = -1, dv = -1;
    const double one = f->distance(u[i], v[i], du, dv);
    EXPECT_EQ(d[i], one) << i;
    EXPECT_EQ(gu[i], du) << i;
    EXPECT_EQ(gv[i], dv) << i;
    outside += one > 0.0;
    inside += one == 0.0;
  }
  EXPECT_GT(outside, 100);
  EXPECT_GT(inside, 10);
  int agree = 0;
  const double h = 1e-7;
  for (std::size_t i = 0; i < n; ++i) {
    double a, b;
    const double fu = (f->distance(u[i] + h, v[i], a, b) - f->distance(u[i] - h, v[i], a, b)) / (2 * h);
    const double fv = (f->distance(u[i], v[i] + h, a, b) - f->distance(u[i], v[i] - h, a, b)) / (2 * h);
    agree += std::abs(fu - gu[i]) <= 1e-4 * (1.0 + std::abs(fu)) && std::abs(fv - gv[i]) <= 1e-4 * (1.0 + std::abs(fv));
  }
  EXPECT_GE(agree, static_cast<int>(n) - 5);  // a step across a cell boundary may disagree
  auto none = std::make_unique<SilhouetteField>();
  std::vector<double> zu(3, 0.1), zd(3, 7.0), zgu(3, 7.0), zgv(3, 7.0);
  none->distances(zu.data(), zu.data(), 3, zd.data(), zgu.data(), zgv.data());
  for (int i = 0; i < 3; ++i) EXPECT_TRUE(zd[i] == 0.0 && zgu[i] == 0.0 && zgv[i] == 0.0);
}

TEST(Silhouette, IsolatedOutliersDoNotWidenIt) {
  // 5 % outliers spread over a box around the rectangle: a few fall close enough to form
  // specks, but the directions 20 px outside the rectangle stay outside most of the way
  // around (measured 49 of 60; with every outlier opening a blob, no density threshold:
  // 0 of 60).
  auto f = std::make_unique<SilhouetteField>();
  Patch p = rectangle();
  std::mt19937 g(3);
  std::uniform_real_distribution<double> u(-30.0, 90.0), v(-30.0, 70.0);
  for (int k = 0; k < 120; ++k) p.add(u(g) / 575.0, v(g) / 575.0, 1.0);
  ASSERT_TRUE(f->build(p.x.data(), p.y.data(), p.z.data(), p.x.size(), Vec3d::Zero(), 1.0));
  int outside = 0, probes = 0;
  double du, dv;
  for (int i = -20; i <= 80; i += 5) {  // the rows 20 px above and below the rectangle
    outside += f->distance(i / 575.0, -20 / 575.0, du, dv) > 10.0 / 575.0;
    outside += f->distance(i / 575.0, 60 / 575.0, du, dv) > 10.0 / 575.0;
    probes += 2;
  }
  for (int j = 0; j <= 40; j += 5) {  // the columns 20 px left and right of it
    outside += f->distance(-20 / 575.0, j / 575.0, du, dv) > 10.0 / 575.0;
    outside += f->distance(80 / 575.0, j / 575.0, du, dv) > 10.0 / 575.0;
    probes += 2;
  }
  EXPECT_GE(outside, probes * 3 / 4) << outside << " of " << probes;
  EXPECT_EQ(f->distance(30 / 575.0, 20 / 575.0, du, dv), 0.0);
}

TEST(Silhouette, RefusesViewsItCannotModel) {
  auto f = std::make_unique<SilhouetteField>();
  Patch p = rectangle();
  EXPECT_FALSE(f->build(p.x.data(), p.y.data(), p.z.data(), 10, Vec3d::Zero(), 1.0));  // too few
  p.z[5] = -0.5f;  // a point behind the camera: not a camera-frame cloud
  EXPECT_FALSE(f->build(p.x.data(), p.y.data(), p.z.data(), p.x.size(), Vec3d::Zero(), 1.0));
  EXPECT_FALSE(f->valid());
  double du, dv;
  EXPECT_EQ(f->distance(0.0, 0.0, du, dv), 0.0);
}

}  // namespace
}  // namespace sqpose
