// SPDX-License-Identifier: BSD-3-Clause
// Proves the zero: after set-up, the voxel grid, the PCA, the LM solver (through the
// fits) and both whole fits allocate nothing, counted by replaced operator new and malloc.
#include <gtest/gtest.h>

#include <memory>
#include <vector>

#include "alloc_counter.hpp"
#include "sqpose/core/fit/pca.hpp"
#include "sqpose/core/fit/superquadric_fit.hpp"
#include "sqpose/core/lm/levenberg_marquardt.hpp"
#include "sqpose/core/voxel/voxel_grid.hpp"
#include "test_clouds.hpp"

namespace sqpose {
namespace {

TEST(Allocation, CounterSeesAllocations) {
  // The counter must work, or every zero below proves nothing.
  test::AllocationScope scope;
  auto v = std::make_unique<std::vector<int>>(100);
  EXPECT_GE(scope.count(), 2);
  if (test::counts_malloc()) {
    test::AllocationScope s2;
    // volatile: g++ -O2 deletes an unused malloc/free pair, and the counter saw 0.
    void* volatile p = std::malloc(16);
    EXPECT_EQ(s2.count(), 1);
    std::free(p);
  }
}

TEST(Allocation, VoxelGridAllocatesNothing) {
  const auto cloud = test::sample_cloud(test::example_superquadric(), 20000, 0.001, 1);
  auto grid = std::make_unique<VoxelGrid>();
  auto coarse = std::make_unique<VoxelGrid>();
  test::AllocationScope scope;
  ASSERT_TRUE(grid->build(cloud, 0.005f, Vec3f(-1, -1, -1)).ok());
  ASSERT_TRUE(coarse->build_from(*grid, 0.02f, Vec3f(-1, -1, -1)).ok());
  EXPECT_EQ(scope.count(), 0);
}

TEST(Allocation, PcaAllocatesNothing) {
  std::vector<float> x(5000), y(5000), z(5000);
  for (int i = 0; i < 5000; ++i) {
    x[i] = float(std::sin(i));
    y[i] = float(std::cos(i * 0.3));
    z[i] = float(i % 7);
  }
  test::AllocationScope scope;
  auto p = compute_pca(x, y, z);
  ASSERT_TRUE(p);
  EXPECT_EQ(scope.count(), 0);
}

TEST(Allocation, WholeFitsAllocateNothing) {
  auto ws = std::make_unique<FitWorkspace>();
  for (int seed = 0; seed < 3; ++seed) {
    const Superquadric sq = test::example_superquadric();
    const Vec3d view = sq.t.normalized();
    const auto cloud = test::sample_cloud(sq, 15000, 0.0015, 10 + seed, &view);
    {
      test::AllocationScope scope;
      auto r = fit_multiscale(cloud, MultiscaleOptions{}, *ws);
      ASSERT_TRUE(r);
      EXPECT_EQ(scope.count(), 0) << "multiscale, seed " << seed;
    }
    {
      // A plane under the object, at its lowest point along its own z axis.
      const Vec3d up = sq.R.col(2);
      double lowest = 1e9;
      for (const Vec3f& p : cloud) lowest = std::min(lowest, up.dot(p.cast<double>()));
      MultiscaleOptions o;
      o.support = {true, {up, -lowest}, 1.0};
      test::AllocationScope scope;
      auto r = fit_multiscale(cloud, o, *ws);
      ASSERT_TRUE(r) << r.error().detail;
      EXPECT_EQ(scope.count(), 0) << "multiscale with a support plane, seed " << seed;
    }
    // The view fit as it is, with free space in front, with a support plane; the radial
    // residual under the mixture.
    MultiscaleOptions front = view_options(), planar = view_options();
    front.free_space = true;
    {
      const Vec3d up = sq.R.col(2);
      double lowest = 1e9;
      for (const Vec3f& p : cloud) lowest = std::min(lowest, up.dot(p.cast<double>()));
      planar.support = {true, {up, -lowest}, 1.0};
    }
    int k = 0;
    for (const MultiscaleOptions& o : {view_options(), front, planar, geometric_options()}) {
      test::AllocationScope scope;
      auto r = fit_multiscale(cloud, o, *ws);
      ASSERT_TRUE(r) << r.error().detail;
      EXPECT_EQ(scope.count(), 0) << "multiscale with the visual hull, variant " << k << ", residual "
                                  << static_cast<int>(o.residual) << ", seed " << seed;
      ++k;
    }
    {
      test::AllocationScope scope;
      auto r = fit_classic(cloud, ClassicOptions{}, *ws);
      ASSERT_TRUE(r);
      EXPECT_EQ(scope.count(), 0) << "classic, seed " << seed;
    }
  }
  // Error paths allocate nothing either.
  const std::vector<Vec3f> bad(5, Vec3f(NAN, 0, 0));
  test::AllocationScope scope;
  EXPECT_FALSE(fit_multiscale(bad, {}, *ws));
  EXPECT_EQ(scope.count(), 0);
}

}  // namespace
}  // namespace sqpose
