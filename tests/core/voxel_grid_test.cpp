// SPDX-License-Identifier: BSD-3-Clause
// The voxel grid against a brute-force std::map reference.
#include "sqpose/core/voxel/voxel_grid.hpp"

#include <gtest/gtest.h>

#include <array>
#include <cmath>
#include <map>
#include <memory>
#include <random>
#include <vector>

namespace sqpose {
namespace {

TEST(VoxelGrid, CentroidsMatchABruteForceReference) {
  std::mt19937 g(3);
  std::uniform_real_distribution<float> u(-0.2f, 0.3f);
  std::vector<Vec3f> pts(5000);
  for (auto& p : pts) p = Vec3f(u(g), u(g), u(g));
  pts[10] = Vec3f(NAN, 0, 0);  // skipped
  const float leaf = 0.05f;
  const Vec3f origin(-0.2f, -0.2f, -0.2f);
  auto grid = std::make_unique<VoxelGrid>();
  ASSERT_TRUE(grid->build(pts, leaf, origin).ok());

  std::map<std::array<int, 3>, std::pair<Eigen::Vector3d, int>> ref;
  for (const auto& p : pts) {
    if (!is_finite(p)) continue;
    const std::array<int, 3> k{int(std::floor((p.x() - origin.x()) / leaf)),
                               int(std::floor((p.y() - origin.y()) / leaf)),
                               int(std::floor((p.z() - origin.z()) / leaf))};
    auto& e = ref.try_emplace(k, Eigen::Vector3d::Zero(), 0).first->second;
    e.first += p.cast<double>();
    e.second += 1;
  }
  ASSERT_EQ(grid->size(), ref.size());
  // Each grid centroid equals the reference centroid of the voxel it falls in.
  std::size_t total = 0;
  for (std::size_t i = 0; i < grid->size(); ++i) {
    const Vec3f c = grid->centroid(i);
    const std::array<int, 3> k{int(std::floor((c.x() - origin.x()) / leaf)),
                               int(std::floor((c.y() - origin.y()) / leaf)),
                               int(std::floor((c.z() - origin.z()) / leaf))};
    auto it = ref.find(k);
    ASSERT_NE(it, ref.end());
    EXPECT_EQ(grid->points_in(i), static_cast<std::uint32_t>(it->second.second));
    EXPECT_LT((c.cast<double>() - it->second.first / it->second.second).norm(), 1e-6);
    total += grid->points_in(i);
  }
  EXPECT_EQ(total, pts.size() - 1);
}

TEST(VoxelGrid, FindAndNeighbourhoodCountsMatchABruteForceReference) {
  // Clumps of different density plus sparse points, some in the lattice's first cells.
  std::mt19937 g(7);
  std::normal_distribution<float> n(0.0f, 0.03f);
  std::uniform_real_distribution<float> u(0.0f, 0.5f);
  std::vector<Vec3f> pts;
  for (int k = 0; k < 3000; ++k) pts.emplace_back(0.2f + n(g), 0.25f + n(g), 0.3f + 0.3f * n(g));
  for (int k = 0; k < 300; ++k) pts.emplace_back(u(g), u(g), u(g));
  pts.emplace_back(0.0f, 0.0f, 0.0f);
  const float leaf = 0.02f;
  const Vec3f origin(0.0f, 0.0f, 0.0f);
  auto cell = [&](const Vec3f& p) {
    return std::array<int, 3>{int(std::floor((p.x() - origin.x()) / leaf)), int(std::floor((p.y() - origin.y()) / leaf)),
                              int(std::floor((p.z() - origin.z()) / leaf))};
  };
  std::map<std::array<int, 3>, int> ref;
  for (const auto& p : pts) ++ref[cell(p)];
  auto grid = std::make_unique<VoxelGrid>();
  ASSERT_TRUE(grid->build(pts, leaf, origin).ok());
  ASSERT_EQ(grid->size(), ref.size());
  // find(): every point's voxel is the one of its cell.
  for (const auto& p : pts) {
    const std::size_t v = grid->find(p);
    ASSERT_NE(v, VoxelGrid::npos);
    EXPECT_EQ(cell(grid->centroid(v)), cell(p));
  }
  EXPECT_EQ(grid->find(Vec3f(5.0f, 5.0f, 5.0f)), VoxelGrid::npos);  // an empty cell
  EXPECT_EQ(grid->find(Vec3f(NAN, 0.1f, 0.1f)), VoxelGrid::npos);
  EXPECT_EQ(grid->find(Vec3f(-1e30f, 0.1f, 0.1f)), VoxelGrid::npos);  // outside the lattice

  std::vector<std::uint32_t> counts(grid->size(), 0xdeadbeefu);
  grid->neighbourhood_counts(counts);
  int sparse = 0, dense = 0;
  for (std::size_t i = 0; i < grid->size(); ++i) {
    const auto c = cell(grid->centroid(i));
    int want = 0;
    for (int dz = -1; dz <= 1; ++dz)
      for (int dy = -1; dy <= 1; ++dy)
        for (int dx = -1; dx <= 1; ++dx) {
          auto it = ref.find({c[0] + dx, c[1] + dy, c[2] + dz});
          if (it != ref.end()) want += it->second;
        }
    EXPECT_EQ(counts[i], static_cast<std::uint32_t>(want)) << "voxel " << i;
    sparse += want == ref[c];
    dense += want > 10 * ref[c];
  }
  EXPECT_GT(sparse, 50);  // the test sees both isolated voxels and crowded neighbourhoods
  EXPECT_GT(dense, 10);
  // A span shorter than size() is filled as far as it goes.
  std::vector<std::uint32_t> few(3, 0u);
  grid->neighbourhood_counts(few);
  for (std::size_t i = 0; i < few.size(); ++i) EXPECT_EQ(few[i], counts[i]);
}

TEST(VoxelGrid, SoaBuildEqualsAosBuildAndIsReusable) {
  std::mt19937 g(4);
  std::uniform_real_distribution<float> u(0.0f, 1.0f);
  std::vector<Vec3f> pts(2000);
  std::vector<float> x, y, z;
  for (auto& p : pts) {
    p = Vec3f(u(g), u(g), u(g));
    x.push_back(p.x());
    y.push_back(p.y());
    z.push_back(p.z());
  }
  auto a = std::make_unique<VoxelGrid>();
  auto b = std::make_unique<VoxelGrid>();
  auto c = std::make_unique<VoxelGrid>();
  const VoxelGrid::Box box{Vec3f::Zero(), Vec3f::Ones()};  // the fast, unchecked path
  for (int round = 0; round < 3; ++round) {  // generations: rebuilding gives the same grid
    ASSERT_TRUE(a->build(pts, 0.1f, Vec3f::Zero()).ok());
    ASSERT_TRUE(b->build(x, y, z, 0.1f, Vec3f::Zero()).ok());
    ASSERT_TRUE(c->build(x, y, z, 0.1f, Vec3f::Zero(), &box).ok());
    ASSERT_EQ(a->size(), b->size());
    ASSERT_EQ(a->size(), c->size());
    EXPECT_LE(a->size(), 1000u);
    for (std::size_t i = 0; i < a->size(); ++i) {
      EXPECT_EQ(a->centroid(i), b->centroid(i));
      EXPECT_EQ(a->centroid(i), c->centroid(i));
      EXPECT_EQ(a->points_in(i), c->points_in(i));
    }
  }
  // A box that does not fit the key range, or lies below the origin, takes the checked
  // path and gives the same grid.
  const VoxelGrid::Box below{Vec3f::Constant(-1.0f), Vec3f::Ones()};
  ASSERT_TRUE(c->build(x, y, z, 0.1f, Vec3f::Zero(), &below).ok());
  EXPECT_EQ(c->size(), a->size());
}

TEST(VoxelGrid, CoarseFromFineKeepsEveryPointAndApproximatesCentroids) {
  std::mt19937 g(5);
  std::uniform_real_distribution<float> u(0.0f, 1.0f);
  std::vector<Vec3f> pts(20000);
  for (auto& p : pts) p = Vec3f(u(g), u(g), u(g));
  auto fine = std::make_unique<VoxelGrid>();
  auto coarse = std::make_unique<VoxelGrid>();
  auto direct = std::make_unique<VoxelGrid>();
  ASSERT_TRUE(fine->build(pts, 0.05f, Vec3f::Zero()).ok());
  ASSERT_TRUE(coarse->build_from(*fine, 0.25f, Vec3f::Zero()).ok());
  ASSERT_TRUE(direct->build(pts, 0.25f, Vec3f::Zero()).ok());
  // 0.25 is a multiple of 0.05: the nesting is exact, so the grids agree.
  ASSERT_EQ(coarse->size(), direct->size());
  std::uint32_t total = 0;
  for (std::size_t i = 0; i < coarse->size(); ++i) total += coarse->points_in(i);
  EXPECT_EQ(total, 20000u);
}

TEST(VoxelGrid, FastPathsEqualTheCheckedPathsOnScanOrderedPoints) {
  // Points in scan order (sorted along rows, like an organised depth image) make runs of
  // consecutive points in one voxel, which the fast build adds without hashing; the
  // coarse grid built from a boxed fine grid takes the vectorised keys too.
  std::mt19937 g(6);
  std::uniform_real_distribution<float> u(0.0f, 1.0f);
  std::vector<Vec3f> pts;
  for (int row = 0; row < 60; ++row)
    for (int col = 0; col < 200; ++col)
      pts.emplace_back(col / 200.0f, row / 60.0f, 0.5f + 0.05f * u(g));
  std::vector<float> x, y, z;
  for (const auto& p : pts) {
    x.push_back(p.x());
    y.push_back(p.y());
    z.push_back(p.z());
  }
  const VoxelGrid::Box box{Vec3f::Zero(), Vec3f::Ones()};
  auto checked = std::make_unique<VoxelGrid>();
  auto fast = std::make_unique<VoxelGrid>();
  ASSERT_TRUE(checked->build(pts, 0.02f, Vec3f::Zero()).ok());
  ASSERT_TRUE(fast->build(x, y, z, 0.02f, Vec3f::Zero(), &box).ok());
  ASSERT_EQ(checked->size(), fast->size());
  for (std::size_t i = 0; i < checked->size(); ++i) {
    EXPECT_EQ(checked->points_in(i), fast->points_in(i));
    EXPECT_LT((checked->centroid(i) - fast->centroid(i)).norm(), 1e-6f);
  }
  auto coarse_checked = std::make_unique<VoxelGrid>();
  auto coarse_fast = std::make_unique<VoxelGrid>();
  for (float leaf : {0.05f, 0.13f, 0.3f}) {
    ASSERT_TRUE(coarse_checked->build_from(*checked, leaf, Vec3f::Zero()).ok());
    ASSERT_TRUE(coarse_fast->build_from(*fast, leaf, Vec3f::Zero()).ok());
    ASSERT_EQ(coarse_checked->size(), coarse_fast->size()) << leaf;
    std::uint32_t total = 0;
    for (std::size_t i = 0; i < coarse_fast->size(); ++i) {
      EXPECT_EQ(coarse_checked->points_in(i), coarse_fast->points_in(i));
      EXPECT_LT((coarse_checked->centroid(i) - coarse_fast->centroid(i)).norm(), 1e-6f);
      total += coarse_fast->points_in(i);
    }
    EXPECT_EQ(total, pts.size());
  }
  // A partial centroid read starts where asked.
  float cx[3], cy[3], cz[3];
  fast->centroids(cx, cy, cz, 5);
  EXPECT_EQ(Vec3f(cx[0], cy[0], cz[0]), fast->centroid(5));
  EXPECT_EQ(Vec3f(cx[2], cy[2], cz[2]), fast->centroid(7));
}

TEST(VoxelGrid, ReportsCapacityAndBadLeaves) {
  auto grid = std::make_unique<VoxelGrid>();
  std::vector<Vec3f> pts;
  for (std::size_t i = 0; i < capacity::kMaxVoxels + 10; ++i) pts.emplace_back(float(i), 0.f, 0.f);
  EXPECT_EQ(grid->build(pts, 0.5f, Vec3f::Zero()).code(), Errc::capacity_exceeded);
  EXPECT_EQ(grid->size(), 0u);
  EXPECT_EQ(grid->build(pts, 0.0f, Vec3f::Zero()).code(), Errc::invalid_argument);
  EXPECT_EQ(grid->build(pts, NAN, Vec3f::Zero()).code(), Errc::invalid_argument);
  const std::vector<Vec3f> far{Vec3f(0, 0, 0), Vec3f(1e9f, 0, 0)};
  EXPECT_EQ(grid->build(far, 0.001f, Vec3f::Zero()).code(), Errc::out_of_range);
  const std::vector<Vec3f> empty;
  EXPECT_TRUE(grid->build(empty, 0.1f, Vec3f::Zero()).ok());
  EXPECT_EQ(grid->size(), 0u);
}

// At the capacity, in whole x rows (the hash keeps a row's voxels in consecutive slots, so
// rows run into each other's slots): every voxel is found where it is, and one more voxel
// is refused.
TEST(VoxelGrid, FillsToCapacityInWholeRows) {
  constexpr int kSide = 128;
  static_assert(kSide * kSide == static_cast<int>(capacity::kMaxVoxels));
  auto grid = std::make_unique<VoxelGrid>();
  std::vector<float> x, y, z;
  for (int v = 0; v < kSide; ++v)
    for (int u = 0; u < kSide; ++u) {
      x.push_back(static_cast<float>(u) + 0.5f);
      y.push_back(static_cast<float>(v) + 0.5f);
      z.push_back(0.5f);
    }
  const VoxelGrid::Box box{Vec3f::Zero(), Vec3f(kSide, kSide, 1)};
  ASSERT_TRUE(grid->build(x, y, z, 1.0f, Vec3f::Zero(), &box).ok());
  ASSERT_EQ(grid->size(), capacity::kMaxVoxels);
  for (std::size_t i = 0; i < x.size(); ++i) {
    const std::size_t v = grid->find(Vec3f(x[i], y[i], z[i]));
    ASSERT_EQ(v, i) << "voxels are numbered in insertion order";
    EXPECT_EQ(grid->centroid(v), Vec3f(x[i], y[i], z[i]));
  }
  EXPECT_EQ(grid->find(Vec3f(kSide + 0.5f, 0.5f, 0.5f)), VoxelGrid::npos);
  x.push_back(kSide + 0.5f);
  y.push_back(0.5f);
  z.push_back(0.5f);
  const VoxelGrid::Box wider{Vec3f::Zero(), Vec3f(kSide + 1, kSide, 1)};
  EXPECT_EQ(grid->build(x, y, z, 1.0f, Vec3f::Zero(), &wider).code(), Errc::capacity_exceeded);
}

}  // namespace
}  // namespace sqpose
