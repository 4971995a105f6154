// SPDX-License-Identifier: BSD-3-Clause
// The fits on clouds sampled from known superquadrics, and on bad input. (Accuracy on
// Kinect-like renders lives in tests/accuracy/fit_accuracy_test.cpp.)
#include "sqpose/core/fit/superquadric_fit.hpp"

#include <gtest/gtest.h>

#include <cmath>
#include <limits>
#include <memory>
#include <vector>

#include "sqpose/core/fit/pca.hpp"
#include "test_clouds.hpp"

namespace sqpose {
namespace {

/// Largest radial distance from the truth's surface samples to the fitted surface.
double surface_gap(const Superquadric& fit, const Superquadric& truth) {
  double worst = 0;
  for (double eta = -1.4; eta <= 1.4; eta += 0.2)
    for (double om = -3.1; om <= 3.1; om += 0.2)
      worst = std::max(worst, fit.radial_distance(truth.surface_point(eta, om)));
  return worst;
}

class FitTest : public ::testing::Test {
 protected:
  std::unique_ptr<FitWorkspace> ws_ = std::make_unique<FitWorkspace>();
};

TEST_F(FitTest, ClassicRecoversAFullNoiseFreeSurface) {
  const Superquadric truth = test::example_superquadric();
  const auto cloud = test::sample_cloud(truth, 3000, 0.0, 1);
  auto r = fit_classic(cloud, ClassicOptions{}, *ws_);
  ASSERT_TRUE(r) << r.error().detail;
  EXPECT_TRUE(is_finite(*r));
  EXPECT_LT((r->superquadric.t - truth.t).norm(), 1e-3);
  EXPECT_LT(surface_gap(r->superquadric, truth), 2e-3);
  EXPECT_NEAR(r->superquadric.volume() / truth.volume(), 1.0, 0.03);
  EXPECT_EQ(r->points_used, 3000u);
  EXPECT_LT(r->error, 1e-4);
}

TEST_F(FitTest, MultiscaleRecoversAFullNoisySurfaceWithFewPoints) {
  const Superquadric truth = test::example_superquadric();
  const auto cloud = test::sample_cloud(truth, 15000, 0.001, 2);
  auto r = fit_multiscale(cloud, MultiscaleOptions{}, *ws_);
  ASSERT_TRUE(r) << r.error().detail;
  EXPECT_TRUE(is_finite(*r));
  EXPECT_LT((r->superquadric.t - truth.t).norm(), 3e-3);
  EXPECT_LT(surface_gap(r->superquadric, truth), 6e-3);
  EXPECT_LT(r->points_used, 1500u);  // a fraction of the 15k points
  EXPECT_GE(r->scales_used, 1);
  EXPECT_EQ(r->points_in, 15000u);
}

TEST_F(FitTest, CoarserStartSetKeepsTheFitAndFallsBackWhenTooCoarse) {
  // MultiscaleOptions::start_leaf_factor: the three short start solves on coarser voxels
  // still lead to the surface; a factor that leaves fewer than kMinStartVoxels voxels
  // gives the first scale's own set, i.e. exactly the fit without the option.
  const Superquadric truth = test::example_superquadric();
  const auto cloud = test::sample_cloud(truth, 15000, 0.001, 2);
  MultiscaleOptions o;
  o.keep_starts = 3;
  auto plain = fit_multiscale(cloud, o, *ws_);
  ASSERT_TRUE(plain) << plain.error().detail;
  o.start_leaf_factor = 1.5;
  auto coarse = fit_multiscale(cloud, o, *ws_);
  ASSERT_TRUE(coarse) << coarse.error().detail;
  EXPECT_TRUE(is_finite(*coarse));
  EXPECT_LT((coarse->superquadric.t - truth.t).norm(), 3e-3);
  EXPECT_LT(surface_gap(coarse->superquadric, truth), 6e-3);
  auto params = [](const FitResult& r) {
    const Superquadric& q = r.superquadric;
    return std::vector<double>{q.a.x(), q.a.y(), q.a.z(), q.e1, q.e2, q.t.x(), q.t.y(), q.t.z(),
                               q.R(0, 0), q.R(1, 1), q.R(2, 2), q.R(0, 1)};
  };
  EXPECT_NE(params(*coarse), params(*plain));  // the starts did run on another set
  for (double too_coarse : {1e3, 1e30}) {  // one voxel; an edge the grid refuses (inf in float)
    o.start_leaf_factor = too_coarse;
    auto fallback = fit_multiscale(cloud, o, *ws_);
    ASSERT_TRUE(fallback) << too_coarse << ": " << fallback.error().detail;
    EXPECT_EQ(params(*fallback), params(*plain)) << too_coarse;
    EXPECT_EQ(fallback->iterations, plain->iterations) << too_coarse;
  }
  for (double bad : {0.5, 0.0, -1.0, std::nan(""), std::numeric_limits<double>::infinity()}) {
    o.start_leaf_factor = bad;
    EXPECT_EQ(fit_multiscale(cloud, o, *ws_).error().code, Errc::invalid_argument) << bad;
  }
}

TEST_F(FitTest, EvaluationErrorMeasuresAnotherSolidAsTheFitMeasuredItsOwn) {
  // evaluation_error: the fit's own result gives back its FitResult::error; a solid moved
  // off the surface a larger one; no evaluation set (no fit yet, after fit_classic): NaN.
  EXPECT_TRUE(std::isnan(evaluation_error(test::example_superquadric(), *ws_)));
  const Superquadric truth = test::example_superquadric();
  const auto cloud = test::sample_cloud(truth, 15000, 0.001, 2);
  auto r = fit_multiscale(cloud, MultiscaleOptions{}, *ws_);
  ASSERT_TRUE(r) << r.error().detail;
  EXPECT_NEAR(evaluation_error(r->superquadric, *ws_), r->error, 1e-6 + 1e-4 * r->error);
  Superquadric moved = r->superquadric;
  moved.t.z() += 0.01;  // 1 cm
  EXPECT_GT(evaluation_error(moved, *ws_), 10.0 * r->error);
  // Weighted evaluation centroids (view_options: eval_weights) the same way.
  auto v = fit_multiscale(cloud, view_options(), *ws_);
  ASSERT_TRUE(v) << v.error().detail;
  EXPECT_NEAR(evaluation_error(v->superquadric, *ws_), v->error, 1e-6 + 1e-4 * v->error);
  // A fit refused for its options, or a classic one, leaves no evaluation set behind.
  MultiscaleOptions bad;
  bad.tau = -1.0;
  ASSERT_FALSE(fit_multiscale(cloud, bad, *ws_));
  EXPECT_TRUE(std::isnan(evaluation_error(v->superquadric, *ws_)));
  ASSERT_TRUE(fit_multiscale(cloud, MultiscaleOptions{}, *ws_));
  ASSERT_TRUE(fit_classic(cloud, ClassicOptions{}, *ws_));
  EXPECT_TRUE(std::isnan(evaluation_error(r->superquadric, *ws_)));
}

TEST_F(FitTest, RadialResidualRecoversAFullNoisySurfaceDespiteOutliers) {
  // The radial residual under the outlier mixture (geometric_options): exact on a full
  // surface, and 5 % uniform outliers in the box around it do not move it.
  const Superquadric truth = test::example_superquadric();
  auto cloud = test::sample_cloud(truth, 15000, 0.001, 2);
  std::mt19937 g(5);
  std::uniform_real_distribution<double> u(-0.12, 0.12);
  for (int i = 0; i < 750; ++i) cloud.push_back((truth.t + Vec3d(u(g), u(g), u(g))).cast<float>());
  auto r = fit_multiscale(cloud, geometric_options(), *ws_);
  ASSERT_TRUE(r) << r.error().detail;
  EXPECT_TRUE(is_finite(*r));
  EXPECT_LT((r->superquadric.t - truth.t).norm(), 2e-3);
  EXPECT_LT(surface_gap(r->superquadric, truth), 4e-3);
  EXPECT_NEAR(r->superquadric.e1, truth.e1, 0.1);
  EXPECT_NEAR(r->superquadric.e2, truth.e2, 0.1);
  auto bad = geometric_options();
  bad.outlier_prior = 1.0;
  EXPECT_EQ(fit_multiscale(cloud, bad, *ws_).error().code, Errc::invalid_argument);
}

TEST_F(FitTest, DensityFilterSetsAsideUniformOutliersAndKeepsTheSurface) {
  // 5 % uniform outliers in the box around a noisy surface: of the start's sample (4096
  // of the points, every ~3.8th), the radius-outlier filter sets aside those away from
  // the surface (a few fall on it and stay) and almost no surface point; a clean cloud
  // loses almost nothing.
  const Superquadric truth = test::example_superquadric();
  auto cloud = test::sample_cloud(truth, 15000, 0.001, 2);
  MultiscaleOptions o;
  o.density_filter = 0.05;
  auto clean = fit_multiscale(cloud, o, *ws_);
  ASSERT_TRUE(clean) << clean.error().detail;
  EXPECT_LT(clean->points_set_aside, 40u);  // < 1 % of the sample
  std::mt19937 g(5);
  std::uniform_real_distribution<double> u(-0.12, 0.12);
  std::vector<bool> is_away;
  for (int i = 0; i < 750; ++i) {
    const Vec3d p = truth.t + Vec3d(u(g), u(g), u(g));
    is_away.push_back(std::abs(truth.radial_distance(p)) > 0.01);  // 1 cm off the surface
    cloud.push_back(p.cast<float>());
  }
  // The outliers the sample holds (the same stride as the fit's).
  const std::size_t n = cloud.size(), m = capacity::kPcaSamples;
  std::size_t away = 0, in_sample = 0;
  for (std::size_t j = 0; j < m; ++j) {
    const std::size_t i = j * n / m;
    if (i >= 15000) {
      ++in_sample;
      away += is_away[i - 15000];
    }
  }
  ASSERT_GT(away, 100u);
  auto r = fit_multiscale(cloud, o, *ws_);
  ASSERT_TRUE(r) << r.error().detail;
  EXPECT_TRUE(is_finite(*r));
  EXPECT_GE(r->points_set_aside, away * 95 / 100);
  EXPECT_LE(r->points_set_aside, in_sample + 40u);
  EXPECT_EQ(r->points_finite, 15750u);
  EXPECT_LT((r->superquadric.t - truth.t).norm(), 3e-3);
  EXPECT_LT(surface_gap(r->superquadric, truth), 6e-3);
  // Without it, nothing is set aside.
  o.density_filter = 0.0;
  auto plain = fit_multiscale(cloud, o, *ws_);
  ASSERT_TRUE(plain);
  EXPECT_EQ(plain->points_set_aside, 0u);
  for (double bad : {-0.1, 1.5, double(NAN)}) {
    o.density_filter = bad;
    EXPECT_EQ(fit_multiscale(cloud, o, *ws_).error().code, Errc::invalid_argument) << bad;
  }
}

TEST_F(FitTest, SingleViewFitKeepsTheVisibleSurface) {
  const Superquadric truth = test::example_superquadric();
  const Vec3d view = (truth.t).normalized();  // a camera at the origin
  const auto cloud = test::sample_cloud(truth, 8000, 0.001, 3, &view);
  for (int method = 0; method < 2; ++method) {
    auto r = method ? fit_multiscale(cloud, MultiscaleOptions{}, *ws_)
                    : fit_classic(cloud, ClassicOptions{}, *ws_);
    ASSERT_TRUE(r) << r.error().detail;
    EXPECT_TRUE(is_finite(*r));
    // The visible points lie on the fitted surface (median radial gap small).
    std::vector<double> d;
    for (const auto& p : cloud) d.push_back(r->superquadric.radial_distance(p.cast<double>()));
    std::nth_element(d.begin(), d.begin() + d.size() / 2, d.end());
    EXPECT_LT(d[d.size() / 2], 3e-3) << "method " << method;
    EXPECT_LT((r->superquadric.t - truth.t).norm(), 0.03) << "method " << method;
  }
}

TEST_F(FitTest, IsDeterministic) {
  const auto cloud = test::sample_cloud(test::example_superquadric(), 5000, 0.002, 4);
  auto a = fit_multiscale(cloud, MultiscaleOptions{}, *ws_);
  auto b = fit_multiscale(cloud, MultiscaleOptions{}, *ws_);
  ASSERT_TRUE(a && b);
  EXPECT_EQ(a->superquadric.a, b->superquadric.a);
  EXPECT_EQ(a->superquadric.t, b->superquadric.t);
  EXPECT_EQ(a->superquadric.R, b->superquadric.R);
  EXPECT_EQ(a->iterations, b->iterations);
  // The default (sized radial residual, hull, three starts), with a fit of another cloud
  // in between so the workspace holds other data: the same bits.
  const Vec3d view = test::example_superquadric().t.normalized();
  const auto seen = test::sample_cloud(test::example_superquadric(), 5000, 0.002, 5, &view);
  auto c = fit_multiscale(seen, view_options(), *ws_);
  ASSERT_TRUE(fit_multiscale(cloud, view_options(), *ws_));
  auto d = fit_multiscale(seen, view_options(), *ws_);
  ASSERT_TRUE(c && d);
  EXPECT_EQ(c->superquadric.a, d->superquadric.a);
  EXPECT_EQ(c->superquadric.t, d->superquadric.t);
  EXPECT_EQ(c->superquadric.R, d->superquadric.R);
  EXPECT_EQ(c->iterations, d->iterations);
}

TEST_F(FitTest, ResultDoesNotDependOnUnitsOrOffset) {
  const auto cloud = test::sample_cloud(test::example_superquadric(), 4000, 0.001, 5);
  std::vector<Vec3f> moved;
  const Vec3f shift(1000.0f, -2000.0f, 500.0f);
  for (const auto& p : cloud) moved.push_back(p * 1000.0f + shift);  // millimetres, far away
  auto a = fit_classic(cloud, ClassicOptions{}, *ws_);
  auto b = fit_classic(moved, ClassicOptions{}, *ws_);
  ASSERT_TRUE(a && b);
  EXPECT_LT((a->superquadric.a * 1000.0 - b->superquadric.a).norm(), 0.5);  // mm
  EXPECT_LT((a->superquadric.t * 1000.0 + shift.cast<double>() - b->superquadric.t).norm(), 0.5);
}

TEST_F(FitTest, SkipsAndCountsNonFinitePoints) {
  auto cloud = test::sample_cloud(test::example_superquadric(), 2000, 0.001, 6);
  for (int i = 0; i < 100; ++i) cloud.insert(cloud.begin() + 7 * i, Vec3f(NAN, 0, INFINITY));
  auto r = fit_multiscale(cloud, MultiscaleOptions{}, *ws_);
  ASSERT_TRUE(r) << r.error().detail;
  EXPECT_EQ(r->points_in, 2100u);
  EXPECT_EQ(r->points_finite, 2000u);
  EXPECT_TRUE(is_finite(*r));
}

TEST_F(FitTest, RejectsEmptyTinyAndAllNanClouds) {
  const std::vector<Vec3f> empty;
  EXPECT_EQ(fit_multiscale(empty, {}, *ws_).error().code, Errc::too_few_points);
  EXPECT_EQ(fit_classic(empty, {}, *ws_).error().code, Errc::too_few_points);
  const std::vector<Vec3f> ten(10, Vec3f(1, 2, 3));
  EXPECT_EQ(fit_multiscale(ten, {}, *ws_).error().code, Errc::too_few_points);
  const std::vector<Vec3f> nans(500, Vec3f(NAN, NAN, NAN));
  EXPECT_EQ(fit_multiscale(nans, {}, *ws_).error().code, Errc::too_few_points);
  const std::vector<Vec3f> same(500, Vec3f(1, 2, 3));
  EXPECT_EQ(fit_multiscale(same, {}, *ws_).error().code, Errc::degenerate);
}

TEST_F(FitTest, CollinearIsAnErrorAndPlanarAThinValidSolid) {
  std::vector<Vec3f> line, plane;
  for (int i = 0; i < 400; ++i) line.emplace_back(0.001f * i, 0.002f * i, 1.0f);
  EXPECT_EQ(fit_multiscale(line, {}, *ws_).error().code, Errc::degenerate);
  EXPECT_EQ(fit_classic(line, {}, *ws_).error().code, Errc::degenerate);
  for (int i = 0; i < 40; ++i)
    for (int j = 0; j < 40; ++j) plane.emplace_back(0.0025f * i, 0.0025f * j, 1.0f);
  for (int method = 0; method < 2; ++method) {
    auto r = method ? fit_multiscale(plane, {}, *ws_) : fit_classic(plane, {}, *ws_);
    ASSERT_TRUE(r) << r.error().detail;
    EXPECT_TRUE(is_finite(*r));
    EXPECT_LT(r->superquadric.a.minCoeff(), 0.02);
  }
}

TEST_F(FitTest, HugeCoordinatesDoNotOverflow) {
  auto cloud = test::sample_cloud(test::example_superquadric(), 2000, 0.001, 7);
  for (auto& p : cloud) p = p * 1e30f;
  auto r = fit_multiscale(cloud, MultiscaleOptions{0.03e30, 0.005e30}, *ws_);
  ASSERT_TRUE(r) << r.error().detail;
  EXPECT_TRUE(is_finite(*r));
}

TEST_F(FitTest, RejectsBadOptionsAndOversizedClouds) {
  const auto cloud = test::sample_cloud(test::example_superquadric(), 500, 0.001, 8);
  MultiscaleOptions o;
  o.s_min = 0;
  EXPECT_EQ(fit_multiscale(cloud, o, *ws_).error().code, Errc::invalid_argument);
  o = {};
  o.scales = 0;
  EXPECT_EQ(fit_multiscale(cloud, o, *ws_).error().code, Errc::invalid_argument);
  o = {};
  o.s_max = 0.001;  // below s_min
  EXPECT_EQ(fit_multiscale(cloud, o, *ws_).error().code, Errc::invalid_argument);
  // The sized residual's exponent and the free-space margin.
  for (double bad : {0.0, -1.0, double(NAN), double(INFINITY)}) {
    o = view_options();
    o.size_exponent = bad;
    EXPECT_EQ(fit_multiscale(cloud, o, *ws_).error().code, Errc::invalid_argument) << bad;
    o = view_options();
    o.free_space = true;
    o.free_space_margin = bad == 0.0 ? -0.01 : bad;
    EXPECT_EQ(fit_multiscale(cloud, o, *ws_).error().code, Errc::invalid_argument) << bad;
  }
  std::vector<Vec3f> big(capacity::kMaxCloudPoints + 1, Vec3f(0, 0, 1));
  EXPECT_EQ(fit_classic(big, {}, *ws_).error().code, Errc::capacity_exceeded);
  // A support prior needs a usable plane.
  for (const PlanePrior& bad : {PlanePrior{true, {Vec3d::Zero(), 0.0}, 1.0},
                                PlanePrior{true, {Vec3d(NAN, 0, 1), 0.0}, 1.0},
                                PlanePrior{true, {Vec3d::UnitZ(), INFINITY}, 1.0},
                                PlanePrior{true, {Vec3d::UnitZ(), 0.0}, -1.0}}) {
    o = {};
    o.support = bad;
    EXPECT_EQ(fit_multiscale(cloud, o, *ws_).error().code, Errc::invalid_argument);
  }
}

TEST_F(FitTest, ChecksTheOptionsBeforeTheCloud) {
  // Every option is checked before any work, so a bad option is reported even for a
  // cloud that is itself unusable, and the workspace keeps no evaluation set.
  const std::vector<Vec3f> empty;
  MultiscaleOptions o = view_options();
  o.silhouette_weight = -1.0;
  EXPECT_EQ(fit_multiscale(empty, o, *ws_).error().code, Errc::invalid_argument);
  o = view_options();
  o.bounds.e_min = 0.0;
  EXPECT_EQ(fit_multiscale(empty, o, *ws_).error().code, Errc::invalid_argument);
  ClassicOptions c;
  c.bounds.e_max = 0.05;  // below e_min
  EXPECT_EQ(fit_classic(empty, c, *ws_).error().code, Errc::invalid_argument);
  EXPECT_TRUE(std::isnan(evaluation_error(test::example_superquadric(), *ws_)));
}

TEST_F(FitTest, SupportPriorRestsTheSolidOnThePlaneAndNeverBelowIt) {
  // The upper, camera-facing part of a box standing on the plane z = 0 (the camera looks
  // down from above): the bottom is not seen, so without the prior nothing says where
  // it is.
  Superquadric truth;
  truth.a = Vec3d(0.04, 0.03, 0.08);
  truth.e1 = truth.e2 = 0.2;
  truth.t = Vec3d(0.1, 0.2, 0.08);
  const Vec3d view(0.3, 0.5, 1.0);
  auto cloud = test::sample_cloud(truth, 4000, 0.001, 21, &view);
  std::erase_if(cloud, [](const Vec3f& p) { return p.z() < 0.03f; });  // bottom part hidden
  const SupportPlane table{Vec3d::UnitZ(), 0.0};
  auto free = fit_multiscale(cloud, {}, *ws_);
  ASSERT_TRUE(free);
  MultiscaleOptions o;
  o.support = {true, table, 1.0};
  auto rest = fit_multiscale(cloud, o, *ws_);
  ASSERT_TRUE(rest) << rest.error().detail;
  EXPECT_TRUE(is_finite(*rest));
  EXPECT_NEAR(support_gap(rest->superquadric, table), 0.0, 1e-3);
  EXPECT_LT(std::abs(support_gap(rest->superquadric, table)), std::abs(support_gap(free->superquadric, table)));
  EXPECT_LT((rest->superquadric.t - truth.t).norm(), (free->superquadric.t - truth.t).norm());
  // A plane a little above the lowest points (a table estimate off by 1 cm): the result
  // is lifted, never left below it.
  o.support = {true, {Vec3d::UnitZ(), -0.04}, 1.0};
  auto lifted = fit_multiscale(cloud, o, *ws_);
  ASSERT_TRUE(lifted) << lifted.error().detail;
  EXPECT_GE(support_gap(lifted->superquadric, o.support.plane), -1e-9);
  // Its error is the lifted solid's (measured again on the evaluation set).
  EXPECT_NEAR(evaluation_error(lifted->superquadric, *ws_), lifted->error, 1e-6 + 1e-4 * lifted->error);
  // A plane that is not under the object is refused, not fitted to.
  for (double d : {-0.12, 0.3, -0.5}) {  // through its middle, far below, far above
    o.support = {true, {Vec3d::UnitZ(), d}, 1.0};
    auto r = fit_multiscale(cloud, o, *ws_);
    ASSERT_FALSE(r) << d;
    EXPECT_EQ(r.error().code, Errc::invalid_argument);
  }
  // The normal need not be unit length.
  o.support = {true, {Vec3d(0, 0, 2), 0.0}, 1.0};
  auto scaled = fit_multiscale(cloud, o, *ws_);
  ASSERT_TRUE(scaled);
  EXPECT_LT((scaled->superquadric.t - rest->superquadric.t).norm(), 1e-6);
  // The sized radial residual (its plane gap under the points' loss) rests it as well,
  // with any robust scale (0: least squares) and plane weight.
  for (const double c : {0.0125, 0.0})
    for (const double w : {1.0, 3.0}) {
      MultiscaleOptions g;
      g.residual = Residual::sized_radial;
      g.robust_scale = c;
      g.support = {true, table, w};
      auto sized = fit_multiscale(cloud, g, *ws_);
      ASSERT_TRUE(sized) << c << " " << w << ": " << sized.error().detail;
      EXPECT_TRUE(is_finite(*sized));
      EXPECT_NEAR(support_gap(sized->superquadric, table), 0.0, 2e-3) << c << " " << w;
      // Closer than without the plane under its robust loss; least squares (c = 0) lands
      // elsewhere (aarch64: 10.2 mm off against 8.5 without the plane), so only resting
      // and finiteness are asked of it.
      if (c > 0.0) {
        EXPECT_LT((sized->superquadric.t - truth.t).norm(), (free->superquadric.t - truth.t).norm()) << c << " " << w;
      }
    }
}

TEST_F(FitTest, AlgebraicErrorIsZeroOnTheSurface) {
  const Superquadric sq = test::example_superquadric();
  const auto on = test::sample_cloud(sq, 1000, 0.0, 9);
  EXPECT_LT(algebraic_error(sq, on), 1e-8);
  std::vector<Vec3f> out;
  for (const auto& p : on) out.push_back(((p.cast<double>() - sq.t) * 1.2 + sq.t).cast<float>());
  EXPECT_GT(algebraic_error(sq, out), 0.01);
}

TEST(Pca, AxesFollowTheSpreadAndAreRightHanded) {
  std::vector<float> x, y, z;
  for (int i = 0; i < 1000; ++i) {
    const double s = std::sin(i * 0.37), c = std::cos(i * 1.3), w = std::sin(i * 2.1);
    x.push_back(float(3 * s));
    y.push_back(float(2 * c));
    z.push_back(float(0.5 * w));
  }
  auto p = compute_pca(x, y, z);
  ASSERT_TRUE(p);
  EXPECT_NEAR(std::abs(p->axes(0, 0)), 1.0, 1e-2);
  EXPECT_NEAR(std::abs(p->axes(1, 1)), 1.0, 1e-2);
  EXPECT_NEAR(p->axes.determinant(), 1.0, 1e-9);
  EXPECT_GT(p->variances[0], p->variances[1]);
  EXPECT_GT(p->variances[1], p->variances[2]);
}

}  // namespace
}  // namespace sqpose
