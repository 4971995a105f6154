// SPDX-License-Identifier: BSD-3-Clause
// Tests of sqpose::synth (the Kinect-v1-like renderer and the object samples) and of the
// sqpose::eval metrics: determinism, geometric exactness, the sensor model's statistics
// (Khoshelham & Elberink 2012), shadows, poses, sample sizes and metric sanity.
#include <algorithm>
#include <chrono>
#include <cmath>
#include <cstdint>
#include <cstdio>
#include <iostream>
#include <limits>
#include <numbers>
#include <optional>
#include <vector>

#include <Eigen/Geometry>
#include <gtest/gtest.h>

#include "sqpose/synth/kinect.hpp"
#include "sqpose/synth/metrics.hpp"
#include "sqpose/synth/random.hpp"
#include "sqpose/synth/sample.hpp"
#include "test_env.hpp"

namespace {

using sqpose::Mat3d;
using sqpose::Superquadric;
using sqpose::Vec3d;
using sqpose::Vec3f;
using namespace sqpose::synth;

constexpr double kPi = std::numbers::pi;

// A camera with no noise, no quantisation and no random effects: exact geometry.
KinectModel ideal_camera() {
  KinectModel c;
  c.sigma_k = 0.0;
  c.disparity_step = 0.0;
  c.grazing_dropout = false;
  c.flying_pixels = false;
  return c;
}

// A table seen straight on, at depth z everywhere.
Plane fronto_parallel(double z) { return Plane{Vec3d(0.0, 0.0, -1.0), z}; }

Mat3d rot(const Vec3d& axis, double angle) {
  return Eigen::AngleAxisd(angle, axis.normalized()).toRotationMatrix();
}

Superquadric make_sq(Vec3d a, double e1, double e2, Mat3d r, Vec3d t) {
  Superquadric s;
  s.a = a;
  s.e1 = e1;
  s.e2 = e2;
  s.R = r;
  s.t = t;
  return s;
}

double quantile(std::vector<double> v, double q) {
  std::sort(v.begin(), v.end());
  return v[static_cast<std::size_t>(q * static_cast<double>(v.size() - 1))];
}

double stddev(const std::vector<double>& v) {
  double m = 0.0;
  for (double x : v) m += x;
  m /= static_cast<double>(v.size());
  double s = 0.0;
  for (double x : v) s += (x - m) * (x - m);
  return std::sqrt(s / static_cast<double>(v.size() - 1));
}

std::size_t count_label(const DepthFrame& f, std::uint16_t label) {
  return static_cast<std::size_t>(std::count(f.label.begin(), f.label.end(), label));
}

// ---------------------------------------------------------------------------------------
// Random numbers

TEST(SynthRandom, SameSeedSameSequenceDifferentSeedDifferent) {
  Rng a(5), b(5), c(6);
  for (int i = 0; i < 100; ++i) {
    const double x = a.uniform();
    EXPECT_EQ(x, b.uniform());
    EXPECT_NE(x, c.uniform());
  }
}

TEST(SynthRandom, GoldenValuesArePlatformIndependent) {
  // std::mt19937_64's 10000th output is fixed by the C++ standard.
  std::mt19937_64 engine;
  engine.discard(9999);
  EXPECT_EQ(engine(), 9981545732273789042ull);
  // Our transforms of it (computed once; any change of algorithm shows up here).
  Rng rng(42);
  EXPECT_DOUBLE_EQ(rng.uniform(), 0.75515553295453897);
  EXPECT_DOUBLE_EQ(rng.uniform(), 0.63903139385469743);
  EXPECT_DOUBLE_EQ(rng.normal(), 1.0945198485006107);
  EXPECT_DOUBLE_EQ(rng.normal(), 1.2616856516484893);
  EXPECT_EQ(rng.below(1000), 381u);
  EXPECT_DOUBLE_EQ(hashed_uniform(7, 3), 0.58293029302807808);
  EXPECT_EQ(mix_seed(0), 0xE220A8397B1DCDAFull);  // SplitMix64's first output for seed 0
}

TEST(SynthRandom, NormalHasUnitMomentsAndUniformIsUniform) {
  Rng rng(1);
  constexpr int n = 200000;
  double s1 = 0, s2 = 0, s4 = 0, u1 = 0;
  int below_half = 0;
  for (int i = 0; i < n; ++i) {
    const double g = rng.normal();
    s1 += g;
    s2 += g * g;
    s4 += g * g * g * g;
    const double u = rng.uniform();
    ASSERT_GE(u, 0.0);
    ASSERT_LT(u, 1.0);
    u1 += u;
    below_half += u < 0.5;
  }
  EXPECT_NEAR(s1 / n, 0.0, 0.01);
  EXPECT_NEAR(s2 / n, 1.0, 0.01);
  EXPECT_NEAR(s4 / n, 3.0, 0.06);  // Gaussian kurtosis
  EXPECT_NEAR(u1 / n, 0.5, 0.003);
  EXPECT_NEAR(static_cast<double>(below_half) / n, 0.5, 0.005);
  double g0 = 0, g1 = 0, t2 = 0;
  for (int j = 0; j < n / 2; ++j) {
    hashed_normal_pair(99, static_cast<std::uint64_t>(j), g0, g1);
    t2 += g0 * g0 + g1 * g1;
  }
  EXPECT_NEAR(t2 / n, 1.0, 0.01);
}

// ---------------------------------------------------------------------------------------
// Geometry helpers

TEST(SynthGeometry, IntersectAndNormalOfASphere) {
  const Superquadric s = make_sq({0.1, 0.1, 0.1}, 1.0, 1.0, Mat3d::Identity(), {0.0, 0.0, 1.0});
  const auto hit = intersect(s, Vec3d::Zero(), Vec3d::UnitZ(), 0.0, 10.0);
  ASSERT_TRUE(hit.has_value());
  EXPECT_NEAR(*hit, 0.9, 1e-6);
  EXPECT_FALSE(intersect(s, Vec3d::Zero(), Vec3d::UnitX(), 0.0, 10.0).has_value());
  EXPECT_FALSE(intersect(s, Vec3d::Zero(), Vec3d::UnitZ(), 0.0, 0.85).has_value());
  const Vec3d p(0.0, 0.1 * std::sin(0.3), 1.0 - 0.1 * std::cos(0.3));
  EXPECT_NEAR((surface_normal(s, p) - (p - s.t).normalized()).norm(), 0.0, 1e-9);
  // A box-like shape: the normal at a face centre is the face's axis.
  const Mat3d r = rot({1, 2, 3}, 0.7);
  const Superquadric b = make_sq({0.05, 0.03, 0.08}, 0.1, 0.1, r, {0.1, 0.0, 1.0});
  EXPECT_NEAR((surface_normal(b, b.to_world({0.0, 0.03, 0.0})) - r.col(1)).norm(), 0.0, 1e-9);
}

TEST(SynthGeometry, SupportDistanceMatchesDenseSampling) {
  Rng rng(3);
  for (int k = 0; k < 16; ++k) {
    const Superquadric s =
        make_sq({rng.uniform(0.02, 0.12), rng.uniform(0.02, 0.12), rng.uniform(0.02, 0.12)},
                rng.uniform(0.1, 1.9), rng.uniform(0.1, 1.9),
                rot({rng.normal(), rng.normal(), rng.normal()}, rng.uniform(0, kPi)),
                {rng.normal(), rng.normal(), rng.normal()});
    const Vec3d u = Vec3d(rng.normal(), rng.normal(), rng.normal()).normalized();
    double sampled = 0.0;
    for (int i = 0; i <= 150; ++i) {
      for (int j = 0; j < 300; ++j) {
        const Vec3d p = s.surface_point(-kPi / 2 + kPi * i / 150.0, -kPi + 2 * kPi * j / 300.0);
        sampled = std::max(sampled, u.dot(p - s.t));
      }
    }
    const double exact = support_distance(s, u);
    EXPECT_GE(exact, sampled - 1e-9) << k;  // no surface point beyond the support plane
    EXPECT_NEAR(exact, sampled, 1e-3 * s.a.maxCoeff()) << k;
  }
  // Along an axis it is the semi-axis.
  const Superquadric s = make_sq({0.03, 0.05, 0.07}, 0.3, 0.6, rot({0, 1, 1}, 1.0), Vec3d::Zero());
  EXPECT_NEAR(support_distance(s, -s.R.col(1)), 0.05, 1e-12);
}

// The first s in [s0, s1] with F <= 1, by marching in fixed steps and bisection (a
// reference: misses only chords shorter than the step).
std::optional<double> reference_hit(const Superquadric& q, const Vec3d& d, double s0, double s1,
                                    double step) {
  auto inside = [&](double s) { return q.inside_outside(s * d) <= 1.0; };
  for (double s = s0; s < s1; s += step) {
    if (!inside(s + step)) continue;
    double lo = s, hi = s + step;
    for (int k = 0; k < 40; ++k) (inside(0.5 * (lo + hi)) ? hi : lo) = 0.5 * (lo + hi);
    return hi;
  }
  return std::nullopt;
}

TEST(SynthGeometry, IntersectAgreesWithFineMarching) {
  Rng rng(21);
  int hits = 0, tracer_only = 0;
  for (int k = 0; k < 20; ++k) {
    const bool non_convex = k >= 16;  // also the fixed-step path for e > 2
    const Superquadric q = make_sq(
        {rng.uniform(0.005, 0.1), rng.uniform(0.005, 0.1), rng.uniform(0.005, 0.1)},
        non_convex ? rng.uniform(2.1, 3.0) : rng.uniform(0.1, 2.0),
        non_convex ? rng.uniform(2.1, 3.0) : rng.uniform(0.1, 2.0),
        rot({rng.normal(), rng.normal(), rng.normal()}, rng.uniform(0, kPi)), {0.0, 0.0, 1.0});
    const double r = q.a.norm();
    for (int j = 0; j < 20; ++j) {
      // Rays from the origin aimed at random points in and around the solid's box.
      const Vec3d target = q.to_world(
          1.1 * q.a.cwiseProduct(Vec3d(rng.uniform(-1, 1), rng.uniform(-1, 1), rng.uniform(-1, 1))));
      const Vec3d d = target.normalized();
      const auto ref = reference_hit(q, d, 1.0 - r, 1.0 + r, 1e-4);
      const auto got = intersect(q, Vec3d::Zero(), d, 0.0, 2.0);
      if (ref) {
        ++hits;
        ASSERT_TRUE(got.has_value()) << k << " " << j;
        EXPECT_NEAR(*got, *ref, 2e-6) << k << " " << j;
      } else if (got) {
        ++tracer_only;  // only a chord thinner than the reference's step may differ
        EXPECT_NEAR(std::pow(q.inside_outside(*got * d), q.e1 / 2), 1.0, 1e-4) << k << " " << j;
      }
    }
  }
  EXPECT_GT(hits, 150);
  EXPECT_LE(tracer_only, 4);
  std::cout << "[ info ] intersect: " << hits << " reference hits, " << tracer_only
            << " tracer-only hits\n";
}

// ---------------------------------------------------------------------------------------
// The renderer

TEST(SynthRender, ExactCameraHitsLieOnTheSurfaceAndTheTable) {
  const KinectModel cam = ideal_camera();
  const RenderedSample r = render_sample(SampleSpec{}, 1, SampleOptions{cam});
  const Superquadric& sq = r.scene.objects[0];
  const std::vector<Vec3f> cloud = back_project(r.frame, cam);
  std::size_t n_obj = 0, n_table = 0;
  for (std::size_t i = 0; i < cloud.size(); ++i) {
    if (r.frame.label[i] == object_label(0)) {
      ++n_obj;
      const double level = std::pow(sq.inside_outside(cloud[i].cast<double>()), sq.e1 / 2) - 1;
      ASSERT_LT(std::abs(level), 1e-4) << i;
    } else if (r.frame.label[i] == label_table) {
      ++n_table;
      ASSERT_LT(std::abs(r.scene.table.signed_distance(cloud[i].cast<double>())), 1e-5) << i;
    }
  }
  EXPECT_GT(n_obj, 1500u);
  EXPECT_GT(n_table, 250000u);
}

TEST(SynthRender, ExactCameraHitsLieOnRandomShapes) {
  const SampleOptions opt{ideal_camera()};
  for (std::uint64_t seed = 0; seed < 8; ++seed) {
    const RenderedSample r = render_sample(draw_spec(seed, opt), seed, opt);
    const Superquadric& sq = r.scene.objects[0];
    const std::vector<Vec3f> cloud = back_project(r.frame, opt.camera);
    std::size_t n_obj = 0;
    for (std::size_t i = 0; i < cloud.size(); ++i) {
      if (r.frame.label[i] != object_label(0)) continue;
      ++n_obj;
      const double level = std::pow(sq.inside_outside(cloud[i].cast<double>()), sq.e1 / 2) - 1;
      ASSERT_LT(std::abs(level), 1e-4) << seed << " " << i;
    }
    EXPECT_GT(n_obj, 300u) << seed;
  }
}

TEST(SynthRender, ThinDiscFacingTheCameraHasItsProjectedArea) {
  Scene scene;
  scene.table = fronto_parallel(3.0);
  scene.objects = {make_sq({0.05, 0.05, 0.002}, 0.1, 1.0, Mat3d::Identity(), {0.0, 0.0, 1.0})};
  const DepthFrame f = render(scene, ideal_camera(), 0);
  const double expected = kPi * 0.05 * 0.05 * 575.0 * 575.0 / (0.998 * 0.998);
  EXPECT_NEAR(static_cast<double>(count_label(f, object_label(0))), expected, 0.02 * expected);
}

TEST(SynthRender, ThinDiscSeenEdgeOnIsNotMissed) {
  // A 4 mm thick disc whose plane contains the view direction: a 2-pixel-wide sliver.
  Scene scene;
  scene.table = fronto_parallel(3.0);
  scene.objects = {
      make_sq({0.05, 0.05, 0.002}, 0.1, 1.0, rot(Vec3d::UnitY(), kPi / 2), {0.0, 0.0, 1.0})};
  const DepthFrame f = render(scene, ideal_camera(), 0);
  const std::size_t n = count_label(f, object_label(0));
  EXPECT_GE(n, 105u);  // 2 columns x ~57 rows
  EXPECT_LE(n, 120u);
}

TEST(SynthRender, NoisyObjectPointsLieNearTheTrueSurface) {
  // The demo can at 0.9 m and random objects at 0.6-1.5 m.
  std::vector<double> dist;
  auto collect = [&](const RenderedSample& r) {
    const std::vector<Vec3f> cloud = back_project(r.frame, SampleOptions{}.camera);
    for (std::size_t i = 0; i < cloud.size(); ++i)
      if (r.frame.label[i] == object_label(0) && !(r.frame.flags[i] & pixel_flag::flying))
        dist.push_back(r.scene.objects[0].radial_distance(cloud[i].cast<double>()));
  };
  collect(render_sample(SampleSpec{}, 11));
  const double demo_median = quantile(dist, 0.5);
  EXPECT_LT(demo_median, 2.5e-3);
  for (std::uint64_t s = 0; s < 10; ++s) collect(make_rendered_sample(s));
  EXPECT_LT(quantile(dist, 0.5), 5e-3);
  EXPECT_LT(quantile(dist, 0.9), 1.5e-2);
  std::cout << "[ info ] radial distance: demo median " << demo_median * 1e3
            << " mm; 10 samples median " << quantile(dist, 0.5) * 1e3 << " mm, 90% "
            << quantile(dist, 0.9) * 1e3 << " mm\n";
}

TEST(SynthRender, NoiseSigmaGrowsWithTheSquareOfDepth) {
  KinectModel cam = ideal_camera();
  cam.sigma_k = 1.425e-3;
  std::vector<double> sigma;
  for (double z : {1.0, 2.0}) {
    Scene scene;
    scene.table = fronto_parallel(z);
    const DepthFrame f = render(scene, cam, 17);
    std::vector<double> err;
    for (float d : f.depth)
      if (d > 0.0f) err.push_back(d - z);
    ASSERT_EQ(err.size(), f.depth.size());
    sigma.push_back(stddev(err));
    EXPECT_NEAR(sigma.back(), 1.425e-3 * z * z, 0.02 * 1.425e-3 * z * z) << z;
  }
  EXPECT_NEAR(sigma[1] / sigma[0], 4.0, 0.1);
  // With quantisation on top: noise plus a rounding error of about step / sqrt(12).
  cam.disparity_step = 1.0 / 8;
  for (double z : {1.0, 2.0}) {
    Scene scene;
    scene.table = fronto_parallel(z);
    const DepthFrame f = render(scene, cam, 17);
    std::vector<double> err;
    for (float d : f.depth) err.push_back(d - z);
    const double step = z * z * cam.disparity_step / (cam.fx * cam.baseline);
    const double expected = std::hypot(1.425e-3 * z * z, step / std::sqrt(12.0));
    EXPECT_NEAR(stddev(err), expected, 0.1 * expected) << z;
  }
}

TEST(SynthRender, DepthsAreOnTheDisparityGrid) {
  const KinectModel cam;
  const RenderedSample r = make_rendered_sample(5);
  std::size_t n = 0;
  for (float d : r.frame.depth) {
    if (d <= 0.0f) continue;
    ++n;
    const double steps = cam.fx * cam.baseline / d / cam.disparity_step;
    ASSERT_NEAR(steps, std::round(steps), 1e-3) << d;
  }
  EXPECT_GT(n, 100000u);
}

// Shadow pixels left and right of the object, per image row.
std::pair<int, int> shadow_sides(const DepthFrame& f) {
  int left = 0, right = 0;
  for (int v = 0; v < f.height; ++v) {
    int u0 = f.width, u1 = -1;
    for (int u = 0; u < f.width; ++u) {
      if (f.label[f.index(u, v)] == object_label(0)) {
        u0 = std::min(u0, u);
        u1 = std::max(u1, u);
      }
    }
    if (u1 < 0) continue;
    for (int u = 0; u < f.width; ++u) {
      if (!(f.flags[f.index(u, v)] & pixel_flag::shadow)) continue;
      left += u < u0;
      right += u > u1;
    }
  }
  return {left, right};
}

TEST(SynthRender, ProjectorShadowFallsOnTheSideAwayFromTheProjector) {
  SampleOptions opt;
  const RenderedSample r = render_sample(SampleSpec{}, 2, opt);
  const auto [left, right] = shadow_sides(r.frame);
  EXPECT_GT(left, 100);  // projector at +x: the shadow is to the left
  EXPECT_LE(right, left / 50);
  opt.camera.baseline = -0.075;  // projector on the other side: the shadow moves
  const auto [left2, right2] = shadow_sides(render_sample(SampleSpec{}, 2, opt).frame);
  EXPECT_GT(right2, 100);
  EXPECT_LE(left2, right2 / 50);
  opt.camera.shadow = false;
  const DepthFrame f = render_sample(SampleSpec{}, 2, opt).frame;
  for (std::uint8_t fl : f.flags) ASSERT_FALSE(fl & pixel_flag::shadow);
}

TEST(SynthRender, GrazingDropoutFollowsTheIncidenceAngle) {
  // A floor seen by a camera tilted 5 degrees down: incidence from ~62 to 90 degrees.
  KinectModel cam = ideal_camera();
  cam.grazing_dropout = true;
  Scene scene;
  const double tilt = 5.0 * kPi / 180.0;
  scene.table = Plane{Vec3d(0.0, -std::cos(tilt), -std::sin(tilt)), 0.6};
  const DepthFrame f = render(scene, cam, 23);
  double expected = 0.0, variance = 0.0;
  int dropped = 0;
  for (int v = 0; v < f.height; ++v) {
    for (int u = 0; u < f.width; ++u) {
      const Vec3d ray = pixel_point(cam, u, v, 1.0);
      const double den = scene.table.n.dot(ray);
      if (den >= 0.0) continue;
      const double z = -scene.table.d / den;
      if (z < 0.45 || z > 4.4) continue;
      const double angle = std::acos(std::abs(den) / ray.norm()) * 180.0 / kPi;
      const double p = std::clamp((angle - 75.0) / 12.0, 0.0, 1.0);
      expected += p;
      variance += p * (1 - p);
      dropped += (f.flags[f.index(u, v)] & pixel_flag::grazing) != 0;
    }
  }
  EXPECT_GT(expected, 1000.0);
  EXPECT_NEAR(dropped, expected, 5.0 * std::sqrt(variance) + 1.0);
}

TEST(SynthRender, FlyingPixelsTakeDepthsBetweenForegroundAndBackground) {
  KinectModel cam = ideal_camera();
  const RenderedSample clean = render_sample(SampleSpec{}, 4, SampleOptions{cam});
  cam.flying_pixels = true;
  const RenderedSample fly = render_sample(SampleSpec{}, 4, SampleOptions{cam});
  const DepthFrame& c = clean.frame;
  const DepthFrame& f = fly.frame;
  int edges = 0, flying = 0;
  for (int v = 1; v + 1 < c.height; ++v) {
    for (int u = 1; u + 1 < c.width; ++u) {
      const std::size_t i = c.index(u, v);
      if (c.depth[i] == 0.0f) continue;
      const std::size_t nb[4] = {i - 1, i + 1, i - static_cast<std::size_t>(c.width),
                                 i + static_cast<std::size_t>(c.width)};
      bool edge = false, between = false;
      for (std::size_t j : nb) {
        if (c.depth[j] == 0.0f || std::abs(c.depth[j] - c.depth[i]) <= cam.flying_jump) continue;
        edge = true;
        const float lo = std::min(c.depth[i], c.depth[j]), hi = std::max(c.depth[i], c.depth[j]);
        between = between || (f.depth[i] > lo && f.depth[i] < hi);
      }
      edges += edge;
      if (f.flags[i] & pixel_flag::flying) {
        ++flying;
        EXPECT_TRUE(edge && between) << u << "," << v;
      } else {
        EXPECT_EQ(f.depth[i], c.depth[i]);
      }
    }
  }
  EXPECT_GT(edges, 40);
  EXPECT_NEAR(flying, 0.5 * edges, 0.2 * edges);
}

TEST(SynthRender, BackProjectIsOrganisedWithNaNForInvalid) {
  const KinectModel cam;
  const RenderedSample r = render_sample(SampleSpec{}, 8);
  const std::vector<Vec3f> cloud = back_project(r.frame, cam);
  ASSERT_EQ(cloud.size(), static_cast<std::size_t>(cam.width * cam.height));
  std::size_t invalid = 0;
  for (std::size_t i = 0; i < cloud.size(); ++i) {
    if (r.frame.depth[i] > 0.0f) {
      ASSERT_TRUE(sqpose::is_finite(cloud[i]));
      ASSERT_EQ(cloud[i].z(), r.frame.depth[i]);
      ASSERT_NE(r.frame.label[i], label_invalid);
    } else {
      ASSERT_TRUE(std::isnan(cloud[i].x()));
      ASSERT_EQ(r.frame.label[i], label_invalid);
      ++invalid;
    }
  }
  EXPECT_GT(invalid, 100u);  // shadows and dropouts at least
}

// Tests assert behaviour, never timing (the renderer's speed is printed by the benchmark
// setup instead): a full frame, identical for equal seeds.
TEST(SynthRender, OneObjectFrameIsFullSizeAndDeterministic) {
  const RenderedSample r = render_sample(SampleSpec{}, 1);
  const DepthFrame a = render(r.scene, KinectModel{}, 7);
  const DepthFrame b = render(r.scene, KinectModel{}, 7);
  ASSERT_EQ(a.depth.size(), 640u * 480u);
  EXPECT_EQ(a.depth, b.depth);
  EXPECT_EQ(a.label, b.label);
}

// ---------------------------------------------------------------------------------------
// Samples

bool same_points(const std::vector<Vec3f>& a, const std::vector<Vec3f>& b) {
  if (a.size() != b.size()) return false;
  for (std::size_t i = 0; i < a.size(); ++i)
    if (a[i] != b[i]) return false;
  return true;
}

TEST(SynthSample, DeterministicForASeed) {
  const ObjectSample a = make_object_sample(12345), b = make_object_sample(12345);
  EXPECT_TRUE(same_points(a.points, b.points));
  EXPECT_EQ(a.truth.a, b.truth.a);
  EXPECT_EQ(a.truth.R, b.truth.R);
  EXPECT_EQ(a.truth.t, b.truth.t);
  EXPECT_EQ(a.seed, 12345u);
  const ObjectSample c = make_object_sample(12346);
  EXPECT_FALSE(same_points(a.points, c.points));
  EXPECT_NE(a.truth.t, c.truth.t);
  // A set's members are reproducible from their recorded seeds.
  const std::vector<ObjectSample> set = make_object_set(4, 77);
  const std::vector<ObjectSample> again = make_object_set(4, 77);
  for (std::size_t i = 0; i < set.size(); ++i) {
    EXPECT_TRUE(same_points(set[i].points, again[i].points)) << i;
    EXPECT_TRUE(same_points(set[i].points, make_object_sample(set[i].seed).points)) << i;
  }
  EXPECT_FALSE(same_points(set[0].points, set[1].points));
  // The demo never changes.
  EXPECT_TRUE(same_points(demo_sample().points, demo_sample().points));
}

TEST(SynthSample, DemoIsAStandingCanAboutNinetyCentimetresAway) {
  const ObjectSample d = demo_sample();
  EXPECT_FALSE(d.lying);
  EXPECT_NEAR(d.truth.t.norm(), 0.9, 1e-9);
  EXPECT_NEAR(std::abs(d.truth.R.col(2).dot(d.table.n)), 1.0, 1e-12);
  EXPECT_EQ(d.truth.a, Vec3d(0.033, 0.033, 0.06));
  EXPECT_GT(d.points.size(), 1500u);
  EXPECT_LT(d.points.size(), 6000u);
  for (const Vec3f& p : d.points) ASSERT_TRUE(sqpose::is_finite(p));
  std::cout << "[ info ] demo sample: " << d.points.size() << " points\n";
}

TEST(SynthSample, PosesShapesAndViewsAreAsSpecified) {
  const SampleOptions opt;
  // 30 objects under qemu (SQPOSE_EMULATED), the counts below halved with them.
  const int count = sqpose::test::emulated() ? 30 : 60, min_count = count / 4, min_shape = count / 12;
  const std::vector<ObjectSample> set = make_object_set(count, 2024);
  int standing = 0, lying = 0, boxes = 0, cylinders = 0, ellipsoids = 0;
  for (const ObjectSample& s : set) {
    const Superquadric& q = s.truth;
    const Vec3d& n = s.table.n;
    ASSERT_NEAR(n.norm(), 1.0, 1e-12);
    ASSERT_NEAR((q.R.transpose() * q.R - Mat3d::Identity()).norm(), 0.0, 1e-12);
    ASSERT_NEAR(q.R.determinant(), 1.0, 1e-12);
    // The longest-axis rule, on a3, and the ranges.
    EXPECT_GE(q.a.z(), 1.25 * std::max(q.a.x(), q.a.y()) - 1e-12);
    EXPECT_GE(q.a.minCoeff(), opt.min_semi_axis);
    EXPECT_LE(q.a.maxCoeff(), opt.max_semi_axis);
    EXPECT_GE(std::min(q.e1, q.e2), 0.1);
    EXPECT_LE(std::max(q.e1, q.e2), 1.0);
    boxes += q.e1 < 0.33 && q.e2 < 0.33;
    cylinders += q.e1 < 0.33 && q.e2 > 0.77;
    ellipsoids += q.e1 > 0.77 && q.e2 > 0.77;
    // Standing: the long axis is the table normal; lying: it is horizontal and one of the
    // other axes is the normal.
    const double up = std::abs(q.R.col(2).dot(n));
    if (s.lying) {
      ++lying;
      EXPECT_LT(up, 1e-12);
      EXPECT_NEAR(std::max(std::abs(q.R.col(0).dot(n)), std::abs(q.R.col(1).dot(n))), 1.0, 1e-12);
    } else {
      ++standing;
      EXPECT_NEAR(up, 1.0, 1e-12);
    }
    // Resting on the table: the lowest point of the solid is on the plane.
    EXPECT_NEAR(s.table.signed_distance(q.t), support_distance(q, -n), 1e-12);
    double lowest = std::numeric_limits<double>::infinity();
    for (int i = 0; i <= 60; ++i)  // the grid contains the poles and the axis points
      for (int j = 0; j < 120; ++j)
        lowest = std::min(lowest, s.table.signed_distance(
                                      q.surface_point(-kPi / 2 + kPi * i / 60, -kPi + kPi * j / 60)));
    EXPECT_GT(lowest, -1e-9);
    EXPECT_LT(lowest, 1e-3);
    // The view: 0.6-1.5 m away, looking down 30-60 degrees (+-5 degrees of roll), the object
    // near the middle of the image, the camera above the table.
    EXPECT_GE(q.t.norm(), 0.6);
    EXPECT_LE(q.t.norm(), 1.5);
    const double down = std::asin(-n.z()) * 180.0 / kPi;
    EXPECT_GE(down, 30.0 - 1e-9);
    EXPECT_LE(down, 60.0 + 1e-9);
    EXPECT_GT(s.table.d, 0.0);
    EXPECT_LT(std::abs(q.t.x() / q.t.z()) * 575.0, 0.15 * 320.0 + 1e-9);
    EXPECT_LT(std::abs(q.t.y() / q.t.z()) * 575.0, 0.15 * 240.0 + 1e-9);
  }
  EXPECT_GT(standing, min_count);
  EXPECT_GT(lying, min_count);
  EXPECT_GT(boxes, min_shape);
  EXPECT_GT(cylinders, min_shape);
  EXPECT_GT(ellipsoids, min_shape);
}

TEST(SynthSample, NoPointLiesBelowTheTableBeyondNoise) {
  const KinectModel cam;
  const double fb = cam.fx * cam.baseline;
  std::size_t n = 0;
  // 10 objects under qemu (SQPOSE_EMULATED).
  for (const ObjectSample& s : make_object_set(sqpose::test::emulated() ? 10 : 30, 99)) {
    for (const Vec3f& pf : s.points) {
      const Vec3d p = pf.cast<double>();
      const double z = p.z();
      // 6 sigma of noise plus one quantisation step, along the ray.
      const double tol = (6.0 * cam.sigma_k + cam.disparity_step / fb) * z * z * p.norm() / z;
      ASSERT_GT(s.table.signed_distance(p), -tol - 1e-5) << s.seed;
      ++n;
    }
  }
  EXPECT_GT(n, 10000u);
}

TEST(SynthSample, SegmentationIsImperfectOnlyWhenAsked) {
  SampleOptions exact;
  exact.imperfect_segmentation = false;
  const RenderedSample p = make_rendered_sample(31, exact);
  EXPECT_EQ(p.sample.points.size(), count_label(p.frame, object_label(0)));
  const RenderedSample q = make_rendered_sample(31);  // the same frame, segmented as usual
  ASSERT_EQ(q.frame.depth, p.frame.depth);
  auto sorted = [](std::vector<Vec3f> v) {
    std::sort(v.begin(), v.end(), [](const Vec3f& a, const Vec3f& b) {
      return std::lexicographical_compare(a.data(), a.data() + 3, b.data(), b.data() + 3);
    });
    return v;
  };
  const std::vector<Vec3f> ps = sorted(p.sample.points), qs = sorted(q.sample.points);
  auto count_missing = [](const std::vector<Vec3f>& from, const std::vector<Vec3f>& in) {
    int n = 0;
    for (const Vec3f& x : from)
      n += !std::binary_search(in.begin(), in.end(), x, [](const Vec3f& a, const Vec3f& b) {
        return std::lexicographical_compare(a.data(), a.data() + 3, b.data(), b.data() + 3);
      });
    return n;
  };
  const int extra = count_missing(qs, ps), missing = count_missing(ps, qs);
  EXPECT_GT(extra, 20);  // bleeding table pixels and attached flying pixels
  EXPECT_GT(missing, 5);  // dropped object pixels
  EXPECT_LT(missing, static_cast<int>(p.sample.points.size()) / 10);
}

TEST(SynthSample, HundredObjectsHaveSaneSizesAndTime) {
  // 25 under qemu (SQPOSE_EMULATED), where each render costs most of a second.
  const int count = sqpose::test::emulated() ? 25 : 100;
  if (sqpose::test::emulated()) std::printf("emulated (SQPOSE_EMULATED): %d objects only\n", count);
  const auto t0 = std::chrono::steady_clock::now();
  const std::vector<ObjectSample> set = make_object_set(count, 1);
  const double sec =
      std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count();
  ASSERT_EQ(set.size(), static_cast<std::size_t>(count));
  std::size_t lo = std::numeric_limits<std::size_t>::max(), hi = 0;
  for (const ObjectSample& s : set) {
    EXPECT_GE(s.points.size(), 300u) << s.seed;
    EXPECT_LE(s.points.size(), 60000u) << s.seed;
    lo = std::min(lo, s.points.size());
    hi = std::max(hi, s.points.size());
    for (const Vec3f& p : s.points) ASSERT_TRUE(sqpose::is_finite(p));
  }
  std::cout << "[ info ] make_object_set(" << count << "): " << sec << " s, points per object " << lo
            << ".." << hi << "\n";
  // No bound on `sec`: tests assert behaviour, never timing (4 s here, 176 s under qemu-aarch64).
}

TEST(SynthSample, UniformOutliersAddTheRightCountInTheEnlargedBox) {
  ObjectSample s = make_object_sample(3);
  const std::size_t n0 = s.points.size();
  Vec3f lo = s.points[0], hi = s.points[0];
  for (const Vec3f& p : s.points) {
    lo = lo.cwiseMin(p);
    hi = hi.cwiseMax(p);
  }
  ObjectSample t = s;
  const std::size_t added = add_uniform_outliers(t, 0.1, 9);
  EXPECT_EQ(added, static_cast<std::size_t>(std::llround(0.1 * static_cast<double>(n0))));
  ASSERT_EQ(t.points.size(), n0 + added);
  EXPECT_TRUE(std::equal(s.points.begin(), s.points.end(), t.points.begin()));
  const Vec3f c = 0.5f * (lo + hi), half = 0.6f * (hi - lo);
  int outside_original = 0;
  for (std::size_t i = n0; i < t.points.size(); ++i) {
    const Vec3f& p = t.points[i];
    ASSERT_TRUE(((p - c).cwiseAbs() - half).maxCoeff() <= 1e-6f);
    outside_original += ((p - lo).minCoeff() < 0.0f) || ((hi - p).minCoeff() < 0.0f);
  }
  EXPECT_GT(outside_original, 0);
  ObjectSample u = s;
  add_uniform_outliers(u, 0.1, 9);
  EXPECT_TRUE(same_points(t.points, u.points));
  ObjectSample w = s;
  EXPECT_EQ(add_uniform_outliers(w, 0.0, 9), 0u);
  EXPECT_EQ(w.points.size(), n0);
}

// ---------------------------------------------------------------------------------------
// Metrics

TEST(EvalMetrics, VolumeIouSanity) {
  using sqpose::eval::volume_iou;
  const Superquadric e = make_sq({0.04, 0.06, 0.1}, 0.7, 0.4, rot({1, 1, 0}, 0.5), {0.1, 0, 1});
  EXPECT_EQ(volume_iou(e, e), 1.0);
  Superquadric far = e;
  far.t.x() += 0.5;
  EXPECT_EQ(volume_iou(e, far), 0.0);
  // An ellipsoid inside a copy of itself stretched 2x along one axis: IoU 1/2.
  const Superquadric el = make_sq({0.03, 0.05, 0.04}, 1.0, 1.0, rot({0, 1, 2}, 0.9), {0, 0, 1});
  Superquadric el2 = el;
  el2.a.y() *= 2.0;
  EXPECT_NEAR(volume_iou(el, el2), 0.5, 0.01);
  EXPECT_NEAR(volume_iou(el2, el), 0.5, 0.01);
  // Two unit-radius spheres one radius apart: lens 5 pi / 12, IoU 5 / 27.
  const Superquadric s1 = make_sq({1, 1, 1}, 1, 1, Mat3d::Identity(), Vec3d::Zero());
  Superquadric s2 = s1;
  s2.t = Vec3d(0.6, 0.8, 0.0);
  EXPECT_NEAR(volume_iou(s1, s2), 5.0 / 27.0, 0.01);
  // A box-like superquadric equals itself turned 90 degrees about an axis of symmetry.
  const Superquadric b = make_sq({0.05, 0.05, 0.1}, 0.2, 0.2, Mat3d::Identity(), Vec3d::Zero());
  Superquadric b2 = b;
  b2.R = rot(Vec3d::UnitZ(), kPi / 2);
  EXPECT_NEAR(volume_iou(b, b2), 1.0, 1e-3);
  // The grid estimate agrees with the analytic volume ratio of nested solids.
  Superquadric big = b;
  big.a *= 1.2;
  EXPECT_NEAR(volume_iou(b, big), b.volume() / big.volume(), 0.01);
}

TEST(EvalMetrics, AxisAndCentroidErrors) {
  using sqpose::eval::centroid_error;
  using sqpose::eval::principal_axis_error_deg;
  const Superquadric t = make_sq({0.03, 0.04, 0.09}, 0.5, 0.5, rot({1, 0, 1}, 0.4), {0, 0, 1});
  EXPECT_EQ(centroid_error(t, t), 0.0);
  Superquadric f = t;
  f.t += Vec3d(0.003, -0.004, 0.0);
  EXPECT_NEAR(centroid_error(f, t), 0.005, 1e-12);
  EXPECT_NEAR(principal_axis_error_deg(t, t), 0.0, 1e-6);
  f.R.col(2) = -t.R.col(2);  // sign-invariant
  f.R.col(1) = -t.R.col(1);
  EXPECT_NEAR(principal_axis_error_deg(f, t), 0.0, 1e-6);
  f.R = rot(t.R.col(0), 30.0 * kPi / 180.0) * t.R;  // tilt the long axis by 30 degrees
  EXPECT_NEAR(principal_axis_error_deg(f, t), 30.0, 1e-6);
  f.R = rot(t.R.col(0), kPi / 2) * t.R;
  EXPECT_NEAR(principal_axis_error_deg(f, t), 90.0, 1e-6);
  // The fit's longest axis is whichever of its semi-axes is largest.
  Superquadric g = t;
  g.a = Vec3d(0.09, 0.04, 0.03);
  g.R.col(0) = t.R.col(2);
  g.R.col(2) = -t.R.col(0);
  EXPECT_NEAR(principal_axis_error_deg(g, t), 0.0, 1e-6);
}

TEST(EvalMetrics, SummaryUsesMedians) {
  using sqpose::eval::ObjectError;
  const std::vector<ObjectError> e = {
      {0.001, 1.0, 0.9}, {0.002, 2.0, 0.4}, {0.010, 40.0, 0.6}, {0.004, 3.0, 0.8}};
  const sqpose::eval::Summary s = sqpose::eval::summarise(e);
  EXPECT_NEAR(s.median_centroid_mm, 3.0, 1e-9);
  EXPECT_NEAR(s.median_axis_deg, 2.5, 1e-9);
  EXPECT_NEAR(s.median_iou, 0.7, 1e-9);
  EXPECT_NEAR(s.frac_iou_ge_05, 0.75, 1e-12);
  EXPECT_TRUE(std::isnan(sqpose::eval::summarise({}).median_iou));
  const double odd[] = {5.0, 1.0, 3.0};
  EXPECT_EQ(sqpose::eval::median(odd), 3.0);
  const sqpose::eval::ObjectError self = sqpose::eval::evaluate(demo_sample().truth,
                                                                demo_sample().truth);
  EXPECT_EQ(self.centroid_m, 0.0);
  EXPECT_EQ(self.iou, 1.0);
}

}  // namespace
