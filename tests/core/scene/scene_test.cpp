// SPDX-License-Identifier: BSD-3-Clause
// The scene pipeline on rendered frames: depth conversion (every encoding, invalid
// pixels), the table plane, clusters and fits of known objects, and every kind of bad
// input (all invalid, no plane, an empty table, a giant object, absurd intrinsics,
// malformed views and options): a clear result or error, never a crash or a hang.
#include <gtest/gtest.h>

#include <cmath>
#include <cstdint>
#include <cstdio>
#include <limits>
#include <memory>
#include <numbers>
#include <vector>

#include "scene_frames.hpp"
#include "sqpose/core/scene/scene.hpp"
#include "sqpose/core/fit/support_plane.hpp"
#include "sqpose/synth/kinect.hpp"
#include "sqpose/synth/table_scene.hpp"

namespace sqpose {
namespace {

using scene::SceneOutcome;

/// A scene plane as the fit's SupportPlane (unit normal).
SupportPlane as_support(const scene::ScenePlane& p) { return {p.n / p.n.norm(), p.d / p.n.norm()}; }

scene::SceneWorkspace& ws() {
  static auto w = std::make_unique<scene::SceneWorkspace>();
  return *w;
}

struct Run {
  Status status;
  scene::SceneResult result;
};

// Depth in metres -> points -> the whole pipeline.
std::unique_ptr<Run> analyse(const std::vector<float>& depth, int w, int h, const scene::Intrinsics& k,
                             const scene::SceneOptions& o = {}) {
  auto run = std::make_unique<Run>();
  auto cloud = scene::depth_to_points(depth, w, h, k, o, ws());
  if (!cloud) {
    run->status = cloud.error();
    return run;
  }
  run->status = scene::analyse_scene(*cloud, o, ws(), run->result);
  return run;
}

std::unique_ptr<Run> analyse(const synth::Scene& sc, std::uint64_t seed = 7) {
  const synth::KinectModel cam;
  const synth::DepthFrame f = synth::render(sc, cam, seed);
  return analyse(f.depth, f.width, f.height, test::intrinsics_of(cam));
}

TEST(SceneDepth, EncodingsAndInvalidPixels) {
  const scene::Intrinsics k{500, 500, 1.5, 0.5};
  scene::SceneOptions o;
  // mm: 0 invalid, 1000 = 1 m; raw Kinect: 2047 invalid; TUM: 5000 = 1 m.
  const std::vector<std::uint16_t> mm = {0, 1000, 2000, 60000, 1000, 1000, 1000, 1000};
  auto c = scene::depth_to_points({mm, 4, 2}, k, o, ws());
  ASSERT_TRUE(c);
  EXPECT_FALSE(is_finite(c->points[0]));
  EXPECT_FLOAT_EQ(c->points[1].z(), 1.0f);
  EXPECT_FLOAT_EQ(c->points[2].z(), 2.0f);
  EXPECT_FALSE(is_finite(c->points[3])) << "60 m is beyond max_depth";
  EXPECT_NEAR(c->points[1].x(), 1.0 * (1 - 1.5) / 500, 1e-7);
  EXPECT_NEAR(c->points[5].y(), 1.0 * (1 - 0.5) / 500, 1e-7);
  const std::vector<std::uint16_t> tum = {5000, 0, 10000, 5000};
  scene::DepthImage ti{tum, 2, 2, scene::DepthEncoding::linear, 1.0 / 5000};
  c = scene::depth_to_points(ti, k, o, ws());
  ASSERT_TRUE(c);
  EXPECT_FLOAT_EQ(c->points[0].z(), 1.0f);
  EXPECT_FLOAT_EQ(c->points[2].z(), 2.0f);
  const std::vector<std::uint16_t> raw = {2047, 900, 1092, 700};
  c = scene::depth_to_points({raw, 2, 2, scene::DepthEncoding::kinect_disparity}, k, o, ws());
  ASSERT_TRUE(c);
  EXPECT_FALSE(is_finite(c->points[0]));
  // Magnenat's fit, the Kinect model of the HAL's fallback table too.
  EXPECT_NEAR(c->points[1].z(), 0.1236 * std::tan(900 / 2842.5 + 1.1863), 1e-6);
  EXPECT_FALSE(is_finite(c->points[2]));  // 1092: beyond 10 m
  EXPECT_NEAR(c->points[3].z(), 0.1236 * std::tan(700 / 2842.5 + 1.1863), 1e-6);
  const float nan = std::numeric_limits<float>::quiet_NaN();
  const std::vector<float> m = {nan, 0.0f, -1.0f, 1.5f};
  c = scene::depth_to_points(m, 2, 2, k, o, ws());
  ASSERT_TRUE(c);
  EXPECT_FALSE(is_finite(c->points[0]));
  EXPECT_FALSE(is_finite(c->points[1]));
  EXPECT_FALSE(is_finite(c->points[2]));
  EXPECT_FLOAT_EQ(c->points[3].z(), 1.5f);
}

TEST(SceneDepth, MalformedImagesAndAbsurdIntrinsicsAreErrors) {
  const scene::SceneOptions o;
  const std::vector<float> d(12, 1.0f);
  const scene::Intrinsics good{525, 525, 319.5, 239.5};
  EXPECT_EQ(scene::depth_to_points(d, 4, 4, good, o, ws()).error().code, Errc::invalid_argument);
  EXPECT_EQ(scene::depth_to_points(d, 0, 12, good, o, ws()).error().code, Errc::invalid_argument);
  const std::vector<float> big(640 * 481, 1.0f);
  EXPECT_EQ(scene::depth_to_points(big, 640, 481, good, o, ws()).error().code, Errc::capacity_exceeded);
  const double inf = std::numeric_limits<double>::infinity(), nan = std::nan("");
  for (const scene::Intrinsics& k : {scene::Intrinsics{0, 525, 2, 1}, scene::Intrinsics{-525, 525, 2, 1},
                                     scene::Intrinsics{nan, 525, 2, 1}, scene::Intrinsics{525, inf, 2, 1},
                                     scene::Intrinsics{1e9, 1e9, 2, 1}, scene::Intrinsics{525, 525, 1e6, 1},
                                     scene::Intrinsics{525, 525, 2, nan}}) {
    auto r = scene::depth_to_points(d, 4, 3, k, o, ws());
    ASSERT_FALSE(r);
    EXPECT_EQ(r.error().code, Errc::invalid_argument);
  }
  const std::vector<std::uint16_t> s(12, 1000);
  scene::DepthImage bad{s, 4, 3, scene::DepthEncoding::linear, 0.0};
  EXPECT_EQ(scene::depth_to_points(bad, good, o, ws()).error().code, Errc::invalid_argument);
}

TEST(SceneDepth, IntrinsicsAreRecoveredFromAnOrganisedCloud) {
  const synth::KinectModel cam;
  const synth::DepthFrame f = synth::render(test::two_objects(), cam, 3);
  const std::vector<Vec3f> pts = synth::back_project(f, cam);
  auto k = scene::estimate_intrinsics({pts, f.width, f.height});
  ASSERT_TRUE(k);
  EXPECT_NEAR(k->fx, cam.fx, 0.01);
  EXPECT_NEAR(k->fy, cam.fy, 0.01);
  EXPECT_NEAR(k->cx, cam.cx, 0.01);
  EXPECT_NEAR(k->cy, cam.cy, 0.01);
  const std::vector<Vec3f> none(640 * 480, Vec3f::Constant(NAN));
  EXPECT_EQ(scene::estimate_intrinsics({none, 640, 480}).error().code, Errc::too_few_points);
}

TEST(Scene, TwoObjectsOnATableAreFoundAndFitted) {
  const synth::Scene sc = test::two_objects();
  auto run = analyse(sc);
  ASSERT_TRUE(run->status.ok()) << run->status.detail();
  const scene::SceneResult& r = run->result;
  EXPECT_EQ(r.outcome, SceneOutcome::objects_found);
  ASSERT_TRUE(r.has_plane);
  EXPECT_GT(r.plane.n.dot(sc.table.n), std::cos(0.5 * 3.14159 / 180));
  EXPECT_NEAR(r.plane.d, sc.table.d, 0.003);
  EXPECT_GT(r.plane.inliers, 100000u);
  ASSERT_EQ(r.objects.size(), 2u);
  for (const scene::SceneObject& o : r.objects) {
    ASSERT_TRUE(o.fitted);
    // Each fit lies at one of the true objects.
    double best = 1e9;
    for (const Superquadric& s : sc.objects) best = std::min(best, (o.fit.superquadric.t - s.t).norm());
    EXPECT_LT(best, 0.01);
    EXPECT_LT(o.base_height, 0.03);
    EXPECT_GT(o.top_height, 0.1);
    EXPECT_LE(o.u0, o.u1);
    EXPECT_LE(o.v0, o.v1);
    // Every point of the object's pixels is in its box and carries its label.
    std::size_t labelled = 0;
    for (int v = o.v0; v <= o.v1; ++v)
      for (int u = o.u0; u <= o.u1; ++u)
        labelled += ws().label[static_cast<std::size_t>(v) * 640 + static_cast<std::size_t>(u)] ==
                    static_cast<std::int32_t>(&o - r.objects.begin());
    EXPECT_EQ(labelled, o.points);
  }
  EXPECT_GE(r.objects[0].points, r.objects[1].points) << "largest first";
  // Deterministic: the same frame gives the same result.
  auto again = analyse(sc);
  ASSERT_EQ(again->result.objects.size(), 2u);
  EXPECT_EQ(again->result.plane.inliers, r.plane.inliers);
  EXPECT_EQ(again->result.objects[0].fit.superquadric.t, r.objects[0].fit.superquadric.t);
}

TEST(Scene, StackedBoxesAreSplitAtTheConcaveCrease) {
  synth::Scene sc;
  sc.table = test::table_plane();
  const Superquadric low = test::standing(sc.table, Vec3d(0, 0, 1.0), Vec3d(0.09, 0.09, 0.03), 0.1, 0.1);
  sc.objects.push_back(low);
  // A smaller box standing on the top face of the first.
  sc.objects.push_back(test::standing(sc.table, low.t + low.a.z() * sc.table.n, Vec3d(0.04, 0.04, 0.06), 0.1, 0.1));
  auto with = analyse(sc);
  ASSERT_TRUE(with->status.ok());
  EXPECT_EQ(with->result.objects.size(), 2u);
  scene::SceneOptions off;
  off.crease_step = 0;
  const synth::KinectModel cam;
  const synth::DepthFrame f = synth::render(sc, cam, 7);
  auto without = analyse(f.depth, f.width, f.height, test::intrinsics_of(cam), off);
  ASSERT_TRUE(without->status.ok());
  EXPECT_EQ(without->result.objects.size(), 1u) << "without creases the stack is one cluster";
}

// A speck cut off from an object by a depth step (as its flying pixels are) joins it when
// it touches the object and lies in its depth range, a pixel ring per step of
// absorb_specks; a speck behind the object never does.
TEST(Scene, SpecksBesideAnObjectAtItsDepthJoinIt) {
  const synth::KinectModel cam = test::ideal_camera();
  synth::DepthFrame f = synth::render(test::two_objects(), cam, 7);
  scene::SceneOptions none;
  none.absorb_specks = 0;
  auto base = analyse(f.depth, f.width, f.height, test::intrinsics_of(cam), none);
  ASSERT_TRUE(base->status.ok());
  ASSERT_EQ(base->result.objects.size(), 2u);
  const scene::SceneObject obj = base->result.objects[0];
  const std::size_t rejected = base->result.rejected_small;
  // On three rows through the middle of the object: 3 pixels right of its rightmost
  // pixel, 2.5 cm nearer than that pixel (a step the clusters do not cross; inside the
  // object's depth range). And 3 x 3 pixels on top of its topmost pixel, 3 cm behind its
  // farthest point (and in front of the table there).
  const int vm = (obj.v0 + obj.v1) / 2;
  auto rightmost = [&](int v) {
    int ue = -1;
    for (int u = obj.u0; u <= obj.u1; ++u)
      if (ws().label[static_cast<std::size_t>(v) * 640 + static_cast<std::size_t>(u)] == obj.label) ue = u;
    return ue;
  };
  for (int dv = -1; dv <= 1; ++dv) {
    const int v = vm + dv, ue = rightmost(v);
    ASSERT_GE(ue, 0);
    ASSERT_LT(ue + 3, f.width);
    const float z = f.depth[f.index(ue, v)];
    ASSERT_GT(z - 0.025f, obj.lo.z() - 0.01f) << "the speck must lie in the object's depth range";
    for (int k = 1; k <= 3; ++k) f.depth[f.index(ue + k, v)] = z - 0.025f;
  }
  int ut = -1;
  for (int u = obj.u0; u <= obj.u1 && ut < 0; ++u)
    if (ws().label[static_cast<std::size_t>(obj.v0) * 640 + static_cast<std::size_t>(u)] == obj.label) ut = u;
  ASSERT_GE(ut, 0);
  ASSERT_GE(obj.v0, 3);
  for (int v = obj.v0 - 3; v < obj.v0; ++v)
    for (int u = ut; u < ut + 3; ++u) {
      ASSERT_GT(f.depth[f.index(u, v)], obj.hi.z() + 0.05f) << "the table there lies farther";
      f.depth[f.index(u, v)] = obj.hi.z() + 0.03f;
    }
  std::size_t points[3] = {};
  for (int steps : {0, 1, 5}) {
    scene::SceneOptions o;
    o.absorb_specks = steps;
    auto run = analyse(f.depth, f.width, f.height, test::intrinsics_of(cam), o);
    ASSERT_TRUE(run->status.ok());
    ASSERT_EQ(run->result.objects.size(), 2u);
    const scene::SceneObject& got = run->result.objects[0];
    points[steps == 0 ? 0 : steps == 1 ? 1 : 2] = got.points;
    if (steps == 0) {
      EXPECT_EQ(run->result.rejected_small, rejected + 2) << "both specks are their own clusters";
    }
    // The labels and the point count agree.
    std::size_t labelled = 0;
    for (int v = got.v0; v <= got.v1; ++v)
      for (int u = got.u0; u <= got.u1; ++u)
        labelled += ws().label[static_cast<std::size_t>(v) * 640 + static_cast<std::size_t>(u)] == got.label;
    EXPECT_EQ(labelled, got.points) << steps;
  }
  EXPECT_EQ(points[0], obj.points);
  EXPECT_EQ(points[1], obj.points + 3) << "one ring: the speck's column next to the object";
  EXPECT_EQ(points[2], obj.points + 9) << "the whole speck in front, none of the one behind";
}

// A cluster inside the solid fitted to a larger object is a piece of it, not an object:
// a patch in the middle of a box's image pushed 3 cm back (test::box_with_sunken_patch)
// joins the box unfitted; with part_fraction 0, or without the frame's hull, it is fitted
// as an object of its own.
TEST(Scene, AClusterInsideAFittedSolidJoinsIt) {
  const synth::KinectModel cam = test::ideal_camera();
  const synth::DepthFrame plain = synth::render(test::one_box(), cam, 7);
  auto base = analyse(plain.depth, plain.width, plain.height, test::intrinsics_of(cam));
  ASSERT_TRUE(base->status.ok());
  ASSERT_EQ(base->result.objects.size(), 1u);
  const scene::SceneObject box = base->result.objects[0];
  std::vector<std::size_t> patch;
  const synth::DepthFrame f = test::box_with_sunken_patch(cam, patch);
  for (std::size_t i : patch) ASSERT_EQ(ws().label[i], 0) << "the patch lies on the box";
  auto count_labelled = [&](const scene::SceneObject& o, std::int32_t l) {
    std::size_t n = 0;
    for (int v = o.v0; v <= o.v1; ++v)
      for (int u = o.u0; u <= o.u1; ++u) n += ws().label[static_cast<std::size_t>(v) * 640 + static_cast<std::size_t>(u)] == l;
    return n;
  };

  scene::SceneOptions off;
  off.part_fraction = 0.0;
  scene::SceneOptions no_hull;
  no_hull.frame_hull = false;
  for (const scene::SceneOptions& o : {off, no_hull}) {
    auto apart = analyse(f.depth, f.width, f.height, test::intrinsics_of(cam), o);
    ASSERT_TRUE(apart->status.ok());
    ASSERT_EQ(apart->result.objects.size(), 2u) << "the patch is a cluster of its own";
    EXPECT_EQ(apart->result.objects[1].points, patch.size());
    EXPECT_TRUE(apart->result.objects[1].fitted);
    EXPECT_EQ(apart->result.objects[1].part_of, -1);
    EXPECT_EQ(apart->result.objects[0].part_points, 0u);
  }

  auto run = analyse(f.depth, f.width, f.height, test::intrinsics_of(cam));
  ASSERT_TRUE(run->status.ok());
  scene::SceneResult& r = run->result;
  EXPECT_EQ(r.outcome, SceneOutcome::objects_found);
  ASSERT_EQ(r.objects.size(), 2u);
  const scene::SceneObject& host = r.objects[0];
  const scene::SceneObject& part = r.objects[1];
  EXPECT_TRUE(host.fitted);
  EXPECT_FALSE(part.fitted);
  EXPECT_EQ(part.part_of, 0);
  EXPECT_EQ(part.points, patch.size());
  EXPECT_EQ(host.part_points, patch.size());
  EXPECT_EQ(host.points + patch.size(), box.points);
  // Every pixel of the object, its part's too, carries its label, inside its box, and
  // its point box holds the part's.
  EXPECT_EQ(count_labelled(host, 0), host.points + host.part_points);
  EXPECT_LE(host.lo.z(), part.lo.z());
  EXPECT_GE(host.hi.z(), part.hi.z());
  EXPECT_EQ(count_labelled(part, 1), 0u);
  for (std::size_t i : patch) EXPECT_EQ(ws().label[i], 0);
  // The box's fit is about what it was without the patch (whose pixels it lacks now).
  EXPECT_LT((host.fit.superquadric.t - box.fit.superquadric.t).norm(), 0.003);
  // Asked again, a part stays a part, counted once (ws().points: the frame's cloud).
  const scene::OrganisedCloud cloud{PointSpan(ws().points, 640 * 480), 640, 480};
  scene::fit_scene_object(cloud, r.plane, scene::SceneOptions{}, ws(), r, 1);
  EXPECT_EQ(r.objects[0].part_points, patch.size());
  EXPECT_EQ(r.objects[1].part_of, 0);
}

// A box standing right behind another, taller, seen over it: a neighbour, never a part.
TEST(Scene, AnObjectRightBehindAnotherIsNotAPart) {
  synth::Scene sc;
  sc.table = test::table_plane();
  const Superquadric front = test::standing(sc.table, Vec3d(0, 0, 1.0), Vec3d(0.07, 0.05, 0.05), 0.2, 0.2);
  const Vec3d away = front.R.col(1);  // along the table, away from the camera
  ASSERT_GT(away.z(), 0.0);
  sc.objects.push_back(front);
  sc.objects.push_back(test::standing(sc.table, Vec3d(0, 0, 1.0) + (0.05 + 0.04 + 0.003) * away,
                                      Vec3d(0.04, 0.04, 0.09), 0.2, 0.2));
  const synth::KinectModel cam = test::ideal_camera();
  const synth::DepthFrame f = synth::render(sc, cam, 7);
  auto run = analyse(f.depth, f.width, f.height, test::intrinsics_of(cam));
  ASSERT_TRUE(run->status.ok());
  ASSERT_EQ(run->result.objects.size(), 2u);
  for (const scene::SceneObject& o : run->result.objects) {
    EXPECT_TRUE(o.fitted);
    EXPECT_EQ(o.part_of, -1);
    EXPECT_EQ(o.part_points, 0u);
  }
}

// No fitted solid passes below the table (SceneOptions::never_below_plane): on rendered
// table scenes where some fits do without it, none does with it, and the lifted solids
// rest on the plane. (The lift alone: rest_max_gap, which reshapes most of them first,
// is off here and tested below.)
TEST(Scene, NoFittedSolidPassesBelowTheTable) {
  double lowest_without = 0.0;
  std::size_t lifted = 0;
  for (std::uint64_t seed = 5000; seed < 5008; ++seed) {
    const synth::TableScene ts = synth::make_table_scene(seed);
    scene::SceneOptions off;
    off.never_below_plane = false;
    off.rest_max_gap = 0.0;
    scene::SceneOptions lift;
    lift.rest_max_gap = 0.0;
    auto a = analyse(ts.frame.depth, ts.frame.width, ts.frame.height, test::intrinsics_of(ts.camera), off);
    auto b = analyse(ts.frame.depth, ts.frame.width, ts.frame.height, test::intrinsics_of(ts.camera), lift);
    ASSERT_TRUE(a->status.ok() && b->status.ok());
    ASSERT_EQ(a->result.objects.size(), b->result.objects.size());
    const SupportPlane plane = as_support(b->result.plane);
    for (std::size_t i = 0; i < b->result.objects.size(); ++i) {
      const scene::SceneObject& x = a->result.objects[i];
      const scene::SceneObject& y = b->result.objects[i];
      if (!x.fitted) continue;
      ASSERT_TRUE(y.fitted);
      const double gap_x = support_gap(x.fit.superquadric, plane), gap_y = support_gap(y.fit.superquadric, plane);
      lowest_without = std::min(lowest_without, gap_x);
      EXPECT_GE(gap_y, -1e-9) << seed << " object " << i;
      if (gap_x < 0.0) {
        ++lifted;
        EXPECT_NEAR(gap_y, 0.0, 1e-9) << "rests on the plane";
        EXPECT_EQ(y.fit.superquadric.a, x.fit.superquadric.a) << "lifted, not reshaped";
      } else {
        EXPECT_EQ(y.fit.superquadric.t, x.fit.superquadric.t);
      }
    }
  }
  // The lift must have had work to do: a raw fit more than 1 mm below the table (measured
  // 2.9 mm on x86-64, 1.7 mm on aarch64; 12 and 11 fits lifted).
  std::printf("lowest raw fit: %.2f mm below the table; %zu lifted\n", -1e3 * lowest_without, lifted);
  EXPECT_LT(lowest_without, -0.001) << "the scenes must hold a fit that passes below the table";
  EXPECT_GT(lifted, 0u);
}

// The error an object reports is that of the solid it reports: measured again once the
// fit is placed on the table (evaluation_error on the fit's evaluation set), not the
// error of the solid before.
TEST(Scene, AnObjectsErrorIsThatOfItsPlacedSolid) {
  std::size_t moved = 0;
  for (std::uint64_t seed = 5000; seed < 5004; ++seed) {
    const synth::TableScene ts = synth::make_table_scene(seed);
    auto run = analyse(ts.frame.depth, ts.frame.width, ts.frame.height, test::intrinsics_of(ts.camera));
    ASSERT_TRUE(run->status.ok());
    const std::size_t n = static_cast<std::size_t>(ts.frame.width) * static_cast<std::size_t>(ts.frame.height);
    const scene::OrganisedCloud cloud{PointSpan(ws().points, n), ts.frame.width, ts.frame.height};  // as analysed
    scene::SceneOptions raw;  // the same fit, not placed
    raw.rest_max_gap = 0.0;
    raw.never_below_plane = false;
    for (const scene::SceneObject& obj : run->result.objects) {
      if (!obj.fitted) continue;
      scene::SceneObject placed = obj, unplaced = obj;
      scene::fit_object(cloud, run->result.plane, raw, ws(), unplaced);
      scene::fit_object(cloud, run->result.plane, {}, ws(), placed);
      ASSERT_TRUE(placed.fitted && unplaced.fitted);
      EXPECT_EQ(placed.fit.error, evaluation_error(placed.fit.superquadric, ws().fit)) << seed;
      if (placed.fit.superquadric.t != unplaced.fit.superquadric.t ||
          placed.fit.superquadric.a != unplaced.fit.superquadric.a) {
        ++moved;
        EXPECT_NE(placed.fit.error, unplaced.fit.error) << seed;
      } else {
        EXPECT_EQ(placed.fit.error, unplaced.fit.error) << seed;
      }
    }
  }
  EXPECT_GT(moved, 3u);
}

// An object standing on the table rests on it (SceneOptions::rest_max_gap): a fit that
// stops short of the plane is stretched down onto it, one that reaches through it shrinks
// onto it, its top kept either way; what rest_on leaves is lifted (never below) or kept.
TEST(Scene, AFitStandingOnTheTableRestsOnItItsTopKept) {
  std::size_t stretched = 0, shrunk = 0;
  for (std::uint64_t seed = 5000; seed < 5008; ++seed) {
    const synth::TableScene ts = synth::make_table_scene(seed);
    scene::SceneOptions raw;  // the fits as they come
    raw.rest_max_gap = 0.0;
    raw.never_below_plane = false;
    const scene::SceneOptions on;
    auto a = analyse(ts.frame.depth, ts.frame.width, ts.frame.height, test::intrinsics_of(ts.camera), raw);
    auto b = analyse(ts.frame.depth, ts.frame.width, ts.frame.height, test::intrinsics_of(ts.camera), on);
    ASSERT_TRUE(a->status.ok() && b->status.ok());
    ASSERT_EQ(a->result.objects.size(), b->result.objects.size());
    const SupportPlane plane = as_support(b->result.plane);
    const double min_cos = std::cos(on.rest_max_tilt_deg * std::numbers::pi / 180.0);
    for (std::size_t i = 0; i < b->result.objects.size(); ++i) {
      const scene::SceneObject& x = a->result.objects[i];
      const scene::SceneObject& y = b->result.objects[i];
      if (!x.fitted || x.part_of >= 0) continue;
      ASSERT_TRUE(y.fitted);
      const Superquadric& sx = x.fit.superquadric;
      const Superquadric& sy = y.fit.superquadric;
      const double gap = support_gap(sx, plane);
      const Vec3d c = (sx.R.transpose() * plane.normal).cwiseAbs();
      int k = 0;
      for (int j = 1; j < 3; ++j)
        if (c[j] > c[k]) k = j;
      // Which ones rest_on takes (its own rules: support_plane_test.cpp).
      Superquadric rested = sx;
      const bool rests = x.base_height < on.support_contact && rest_on(rested, plane, on.rest_max_gap, min_cos) > 0.0;
      EXPECT_GE(support_gap(sy, plane), -1e-9) << seed << " object " << i << " never below";
      if (rests) {
        ++(gap > 0.0 ? stretched : shrunk);
        EXPECT_EQ(sy.a, rested.a) << seed << " object " << i;
        EXPECT_NEAR(support_gap(sy, plane), 0.0, 1e-9) << seed << " object " << i << " rests on the plane";
        EXPECT_NEAR(sy.support(plane.normal), sx.support(plane.normal), 1e-3) << "its top stays";
        EXPECT_EQ(sy.a[k] > sx.a[k], gap > 0.0) << "grown down, or shrunk up";
        EXPECT_EQ(sy.R, sx.R);
      } else if (gap < 0.0) {
        EXPECT_NEAR(support_gap(sy, plane), 0.0, 1e-9) << seed << " object " << i << " lifted";
        EXPECT_EQ(sy.a, sx.a) << seed << " object " << i;
      } else {
        EXPECT_EQ(sy.t, sx.t) << seed << " object " << i;
        EXPECT_EQ(sy.a, sx.a) << seed << " object " << i;
      }
    }
  }
  EXPECT_GT(stretched, 0u) << "the scenes must hold a fit that stops short of the table";
  EXPECT_GT(shrunk, 0u) << "and one that reaches through it";
}

TEST(SceneBadInput, EverythingInvalidIsNoValidPoints) {
  const std::vector<float> zero(640 * 480, 0.0f);
  auto run = analyse(zero, 640, 480, {525, 525, 319.5, 239.5});
  ASSERT_TRUE(run->status.ok());
  EXPECT_EQ(run->result.outcome, SceneOutcome::no_valid_points);
  EXPECT_FALSE(run->result.has_plane);
  EXPECT_TRUE(run->result.objects.empty());
}

TEST(SceneBadInput, AWallFacingTheCameraIsNoPlane) {
  // A wall 1.5 m ahead: a plane, but vertical (its normal is the viewing direction).
  std::vector<float> wall(640 * 480, 1.5f);
  auto run = analyse(wall, 640, 480, {525, 525, 319.5, 239.5});
  ASSERT_TRUE(run->status.ok());
  EXPECT_EQ(run->result.outcome, SceneOutcome::no_plane);
  EXPECT_TRUE(run->result.objects.empty());
  // Random depths: no plane at all.
  std::vector<float> noise(640 * 480);
  std::uint64_t x = 1;
  for (float& z : noise) {
    x = x * 6364136223846793005ull + 1442695040888963407ull;
    z = 0.5f + 3.0f * static_cast<float>(x >> 40) / float(1 << 24);
  }
  run = analyse(noise, 640, 480, {525, 525, 319.5, 239.5});
  ASSERT_TRUE(run->status.ok());
  EXPECT_EQ(run->result.outcome, SceneOutcome::no_plane);
}

TEST(SceneBadInput, APlaneTheCameraSeesThroughIsNoSupport) {
  // "Up" known to be 45 degrees below the optical axis (the mount's), within 25 degrees;
  // in view only a ramp 41 degrees off level with a block in front of it
  // (test::ramp_with_a_block), at the Kinect's depth steps. Planes within the cone cut
  // the ramp and the block along strips, and the camera sees the ramp beyond them, inside
  // their extent: no support plane, no made-up object on one.
  const double s = std::sqrt(0.5);
  const Vec3d n = test::ramp_normal();
  const scene::Intrinsics k{575, 575, 319.5, 239.5};
  std::vector<float> depth(640 * 480);
  for (int v = 0; v < 480; ++v)
    for (int u = 0; u < 640; ++u) {
      float z = test::ramp_with_a_block(u, v, k.fx, k.fy, k.cx, k.cy);
      // Quantised as the Kinect's 11-bit disparity is (z = 0.1236 tan(raw / 2842.5 + 1.1863)).
      if (z > 0.0f) {
        const double raw = std::round((std::atan(z / 0.1236) - 1.1863) * 2842.5);
        z = static_cast<float>(0.1236 * std::tan(raw / 2842.5 + 1.1863));
      }
      depth[static_cast<std::size_t>(v * 640 + u)] = z;
    }
  scene::SceneOptions o;
  o.up_hint = Vec3d(0, -s, -s);
  o.max_tilt_deg = 25.0;
  auto run = analyse(depth, 640, 480, k, o);
  ASSERT_TRUE(run->status.ok());
  EXPECT_EQ(run->result.outcome, SceneOutcome::no_plane);
  EXPECT_TRUE(run->result.objects.empty());
  // Without the test such a cut is taken for a table, and what lies in front of it for
  // objects on it.
  o.max_see_through = 1.0;
  run = analyse(depth, 640, 480, k, o);
  ASSERT_TRUE(run->status.ok());
  EXPECT_TRUE(run->result.has_plane);
  EXPECT_FALSE(run->result.objects.empty());
  EXPECT_GT(std::acos(std::abs(run->result.plane.n.normalized().dot(n))), 10.0 * 3.14159265358979 / 180.0);
  // A real table with a box on it passes (nothing is seen through a table): the suite's
  // other scenes, and this one.
  auto table = analyse(test::one_box());
  ASSERT_TRUE(table->status.ok());
  EXPECT_EQ(table->result.objects.size(), 1u);
}

TEST(SceneBadInput, AnEmptyTableIsNothingOnThePlane) {
  synth::Scene sc;
  sc.table = test::table_plane();
  auto run = analyse(sc);
  ASSERT_TRUE(run->status.ok());
  EXPECT_EQ(run->result.outcome, SceneOutcome::nothing_on_plane);
  EXPECT_TRUE(run->result.has_plane);
  EXPECT_TRUE(run->result.objects.empty());
}

TEST(SceneBadInput, AGiantObjectIsRejectedNotFitted) {
  synth::Scene sc;
  sc.table = test::table_plane(45.0, 1.2);
  // A 1.2 m wide box standing in front of the camera, filling most of the frame.
  sc.objects.push_back(test::standing(sc.table, Vec3d(0, 0, 1.2), Vec3d(0.6, 0.3, 0.4), 0.1, 0.1));
  auto run = analyse(sc);
  ASSERT_TRUE(run->status.ok());
  EXPECT_TRUE(run->result.objects.empty());
  EXPECT_NE(run->result.outcome, SceneOutcome::objects_found);
  if (run->result.has_plane) {
    EXPECT_GE(run->result.rejected_large, 1u);
  }
}

TEST(SceneBadInput, MalformedViewsAndOptionsAreErrors) {
  scene::SceneResult r;
  const std::vector<Vec3f> pts(100, Vec3f(0, 0, 1));
  EXPECT_EQ(scene::analyse_scene({pts, 10, 11}, {}, ws(), r).code(), Errc::invalid_argument);
  EXPECT_EQ(scene::analyse_scene({pts, 0, 0}, {}, ws(), r).code(), Errc::invalid_argument);
  scene::SceneOptions o;
  o.max_tilt_deg = 0;
  EXPECT_EQ(scene::analyse_scene({pts, 10, 10}, o, ws(), r).code(), Errc::invalid_argument);
  o = {};
  o.min_cluster_points = 5;
  EXPECT_EQ(scene::analyse_scene({pts, 10, 10}, o, ws(), r).code(), Errc::invalid_argument);
  o = {};
  o.jump_a = std::nan("");
  EXPECT_EQ(scene::analyse_scene({pts, 10, 10}, o, ws(), r).code(), Errc::invalid_argument);
  o = {};
  o.up_hint = Vec3d::Zero();
  EXPECT_EQ(scene::analyse_scene({pts, 10, 10}, o, ws(), r).code(), Errc::invalid_argument);
  o = {};
  o.absorb_specks = -1;
  EXPECT_EQ(scene::analyse_scene({pts, 10, 10}, o, ws(), r).code(), Errc::invalid_argument);
  o = {};
  o.part_fraction = 1.5;
  EXPECT_EQ(scene::analyse_scene({pts, 10, 10}, o, ws(), r).code(), Errc::invalid_argument);
  o = {};
  o.part_margin = std::nan("");
  EXPECT_EQ(scene::analyse_scene({pts, 10, 10}, o, ws(), r).code(), Errc::invalid_argument);
  o = {};
  o.part_fraction = std::nan("");
  EXPECT_EQ(scene::analyse_scene({pts, 10, 10}, o, ws(), r).code(), Errc::invalid_argument);
  o = {};
  o.part_margin = 1.5;
  EXPECT_EQ(scene::analyse_scene({pts, 10, 10}, o, ws(), r).code(), Errc::invalid_argument);
}

}  // namespace
}  // namespace sqpose

namespace sqpose {
namespace {

// The hull's occluders on a hand-made 40 x 30 frame: the object (label 0) at 1.00-1.10 m
// in pixels 15..24 x 10..19; around it one pixel of every kind.
TEST(SceneOccluders, ReportExactlyWhatStoodInFront) {
  constexpr int w = 40, h = 30;
  std::vector<Vec3f> pts(static_cast<std::size_t>(w) * h, Vec3f(NAN, NAN, NAN));
  std::vector<std::int32_t> labels(pts.size(), scene::kLabelInvalid);
  auto at = [&](int u, int v, float z, std::int32_t l) {
    const std::size_t i = static_cast<std::size_t>(v) * w + u;
    pts[i] = Vec3f((static_cast<float>(u) - 20.0f) * z / 50.0f, (static_cast<float>(v) - 15.0f) * z / 50.0f, z);
    labels[i] = l;
  };
  for (int v = 10; v <= 19; ++v)
    for (int u = 15; u <= 24; ++u) at(u, v, 1.0f + 0.01f * static_cast<float>(u - 15), 0);
  at(12, 12, 1.05f, 1);                          // another object, nearer than zmax - 1 cm: occludes
  at(13, 12, 1.095f, 1);                         // another object, within the margin: does not
  at(26, 14, 1.095f, scene::kLabelBackground);   // background at the object's depth: may be it
  at(27, 14, 1.105f, scene::kLabelBackground);   // background behind zmax + 1 cm: free space
  at(26, 16, 0.50f, scene::kLabelRejected);      // a rejected speck in front: occludes
  at(20, 22, 0.50f, scene::kLabelPlane);         // plane: free space, never
  at(0, 0, 0.50f, 1);                            // outside the window (box grown by 4 px): never
  const scene::OrganisedCloud frame{PointSpan(pts), w, h};
  const scene::PixelBox box{15, 10, 24, 19};
  std::vector<float> u(1024), v(1024);  // more than the window's 18 x 18 pixels: no stride
  const OccludedDirections d = scene::occluded_directions(frame, labels, 0, box, 1.09f, u, v);
  ASSERT_EQ(d.n, 3u);
  const float want[3][2] = {{12, 12}, {26, 14}, {26, 16}};  // scan order
  for (std::size_t k = 0; k < 3; ++k) {
    EXPECT_NEAR(d.u[k], (want[k][0] - 20.0f) / 50.0f, 1e-6f) << k;
    EXPECT_NEAR(d.v[k], (want[k][1] - 15.0f) / 50.0f, 1e-6f) << k;
  }
  // Capacity smaller than the window: a stride, never past the spans.
  std::vector<float> su(5), sv(5);
  const OccludedDirections s = scene::occluded_directions(frame, labels, 0, box, 1.09f, su, sv);
  EXPECT_LE(s.n, 5u);
  // Malformed input: nothing.
  EXPECT_EQ(scene::occluded_directions(frame, std::span<const std::int32_t>(labels).first(10), 0, box, 1.09f, u, v).n, 0u);
  EXPECT_EQ(scene::occluded_directions(frame, labels, 0, scene::PixelBox{}, 1.09f, u, v).n, 0u);
  EXPECT_EQ(scene::occluded_directions(frame, labels, 0, box, 1.09f, {}, {}).n, 0u);
}

// An object's box is that of its pixels: lo.z() is its nearest reading (the daemon's
// near-limit rule reads it), hi.z() its farthest, over every pixel labelled as it.
TEST(SceneNearest, AnObjectsBoxIsThatOfItsPixels) {
  std::size_t checked = 0;
  for (std::uint64_t seed = 5000; seed < 5004; ++seed) {
    const synth::TableScene ts = synth::make_table_scene(seed);
    auto run = analyse(ts.frame.depth, ts.frame.width, ts.frame.height, test::intrinsics_of(ts.camera));
    ASSERT_TRUE(run->status.ok());
    for (const scene::SceneObject& o : run->result.objects) {
      if (o.part_of >= 0) continue;
      float lo = INFINITY, hi = -INFINITY;
      for (std::size_t i = 0; i < ts.frame.depth.size(); ++i) {
        if (ws().label[i] != o.label) continue;
        lo = std::min(lo, ws().points[i].z());
        hi = std::max(hi, ws().points[i].z());
      }
      EXPECT_FLOAT_EQ(o.lo.z(), lo) << seed;
      EXPECT_FLOAT_EQ(o.hi.z(), hi) << seed;
      ++checked;
    }
  }
  EXPECT_GT(checked, 8u);
}

}  // namespace
}  // namespace sqpose
