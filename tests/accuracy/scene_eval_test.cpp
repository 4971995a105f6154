// SPDX-License-Identifier: BSD-3-Clause
// How well the scene pipeline finds and fits objects, measured against ground truth:
//  - synthetic table scenes (2-6 superquadrics, touching and occluding, full Kinect-like
//    frames): segmentation score and per-object fit accuracy of the scene pipeline against
//    the object-only fit of the same frame's true object pixels;
//  - the real OSD scenes (per-point labels): objects found, over/under-segmentation;
//  - the PCL milk/Clorox scene: the carton (milk.pcd is its exact segmentation) is found.
// and, for the frame's hull, the same clusters through the view fit, whose hull knows
// nothing of the neighbours in front.
// The numbers are printed and recorded (RecordProperty); the thresholds are regression
// guards with a margin over what the pipeline reaches, not targets (docs/scene.md has the
// figures).
#include <gtest/gtest.h>

#include "test_env.hpp"

#include <algorithm>
#include <cstdio>
#include <cstdlib>
#include <cstring>
#include <filesystem>
#include <memory>
#include <string>
#include <unordered_set>
#include <vector>

#include "sqpose/core/fit/support_plane.hpp"
#include "sqpose/core/scene/scene.hpp"
#include "sqpose/io/cloud_io.hpp"
#include "sqpose/synth/metrics.hpp"
#include "sqpose/synth/table_scene.hpp"
#include "status_assert.hpp"

namespace sqpose {
namespace {

std::unique_ptr<scene::SceneWorkspace> g_ws;
scene::SceneWorkspace& ws() {
  if (!g_ws) g_ws = std::make_unique<scene::SceneWorkspace>();
  return *g_ws;
}

std::vector<int> cluster_labels(std::size_t n) {
  std::vector<int> c(n);
  for (std::size_t i = 0; i < n; ++i) c[i] = ws().label[i] >= 0 ? ws().label[i] : -1;
  return c;
}

using scene::own_objects;

scene::Intrinsics intrinsics_of(const synth::KinectModel& m) { return {m.fx, m.fy, m.cx, m.cy}; }

/// The q-quantile (lower) of the centroid errors, mm; 0 when empty.
double centroid_quantile_mm(const std::vector<eval::ObjectError>& e, double q) {
  std::vector<double> c;
  for (const eval::ObjectError& x : e) c.push_back(x.centroid_m * 1e3);
  std::sort(c.begin(), c.end());
  return c.empty() ? 0.0 : c[static_cast<std::size_t>(q * static_cast<double>(c.size()))];
}

void print_summary(const char* what, const std::vector<eval::ObjectError>& e) {
  const eval::Summary s = eval::summarise(e);
  std::printf("  %-22s centroid %.2f mm (p75 %.2f, p90 %.2f), axis %.2f deg, IoU %.3f\n", what, s.median_centroid_mm,
              centroid_quantile_mm(e, 0.75), centroid_quantile_mm(e, 0.9), s.median_axis_deg, s.median_iou);
}

/// What the evaluation of the synthetic scenes gathers: the segmentation counts and, per
/// fitted object, the scene fit's error and its references' (the object-only fit of its
/// true pixels, the scene's cluster through the occlusion-blind view fit, the scene's own
/// fit of the true pixels, the object rendered alone).
struct SyntheticTally {
  std::size_t objects = 0, found = 0, over = 0, under = 0, spurious = 0;
  std::vector<eval::ObjectError> scene_err, alone_err, blind_err, same_err, isolated_err;
};

/// One rendered scene with its truth: the object index (or -1) and the scene's label of
/// every pixel, and the points.
struct TruthFrame {
  const synth::TableScene& ts;
  std::vector<int> truth;
  std::vector<std::int32_t> labels;
  std::vector<Vec3f> pts;
  int w = 0, h = 0;
};

TruthFrame truth_frame(const synth::TableScene& ts) {
  TruthFrame t{ts, {}, {}, synth::back_project(ts.frame, ts.camera), ts.frame.width, ts.frame.height};
  const std::size_t n = ts.frame.depth.size();
  t.truth.resize(n);
  for (std::size_t i = 0; i < n; ++i)
    t.truth[i] = ts.frame.label[i] >= synth::object_label(0) ? ts.frame.label[i] - synth::object_label(0) : -1;
  // The true labels in the scene's terms, for the occluder rule of the perfect
  // segmentation's fit.
  t.labels.resize(n);
  for (std::size_t i = 0; i < n; ++i)
    t.labels[i] = !(t.pts[i].z() > 0.0f)                        ? scene::kLabelInvalid
                  : ts.frame.label[i] == synth::label_table ? scene::kLabelPlane
                  : t.truth[i] >= 0                         ? t.truth[i]
                                                            : scene::kLabelBackground;
  return t;
}

/// The scene's own fit on object k's true pixels `alone`, its hull told the truth: what a
/// perfect segmentation would give (occluded directions by the scene's rule, from the true
/// labels), rested on the plane and lifted onto it as the scene does.
Result<FitResult> perfectly_segmented_fit(const TruthFrame& t, int k, const std::vector<Vec3f>& alone,
                                          const scene::SceneOptions& opt, const scene::SceneResult& res,
                                          FitWorkspace& fit_ws) {
  std::vector<float> ou(capacity::kMaxOccludedDirections), ov(capacity::kMaxOccludedDirections);
  const int w = t.w, h = t.h;
  scene::PixelBox box{w, h, -1, -1};
  float zmax = -INFINITY;
  for (int v = 0; v < h; ++v)
    for (int u = 0; u < w; ++u) {
      const std::size_t i = static_cast<std::size_t>(v) * w + u;
      if (t.truth[i] != k || !(t.pts[i].z() > 0.0f)) continue;
      box.u0 = std::min(box.u0, u), box.u1 = std::max(box.u1, u);
      box.v0 = std::min(box.v0, v), box.v1 = std::max(box.v1, v);
      zmax = std::max(zmax, t.pts[i].z());
    }
  MultiscaleOptions same = opt.fit;
  same.silhouette = alone.size() >= opt.frame_hull_min_points;
  if (!same.silhouette) same.keep_starts = 1;
  same.occluded = scene::occluded_directions({t.pts, w, h}, t.labels, k, box, zmax, ou, ov);
  auto r = fit_multiscale(alone, same, fit_ws);
  if (!r) return r;
  double base = INFINITY;
  for (const Vec3f& q : alone) base = std::min(base, double(res.plane.n.dot(q.cast<double>()) + res.plane.d));
  scene::place_on_plane(r->superquadric, res.plane, base / res.plane.n.norm(), opt);
  return r;
}

/// The view fit of object `gt` rendered alone on the table (no neighbour to hide it):
/// what occlusion and segmentation cost together. False when the fit fails.
bool fit_rendered_alone(const synth::TableScene& ts, const Superquadric& gt, int s, FitWorkspace& fit_ws,
                        eval::ObjectError& err) {
  synth::Scene one = ts.scene;
  one.objects = {gt};
  const synth::DepthFrame f1 = synth::render(one, ts.camera, 77 + static_cast<std::uint64_t>(s));
  const std::vector<Vec3f> p1 = synth::back_project(f1, ts.camera);
  std::vector<Vec3f> iso;
  for (std::size_t i = 0; i < p1.size(); ++i)
    if (f1.label[i] == synth::object_label(0)) iso.push_back(p1[i]);
  auto q = fit_multiscale(iso, view_options(), fit_ws);
  if (q) err = eval::evaluate(q->superquadric, gt);
  return q.has_value();
}

/// Scene s (seed 1000 + s): its plane and segmentation checked and counted, each found
/// and fitted object's errors tallied (and written to `dump`, if open); with
/// `render_alone`, also each object rendered alone.
void evaluate_scene(int s, bool render_alone, std::FILE* dump, FitWorkspace& fit_ws, SyntheticTally& tally) {
  const synth::TableScene ts = synth::make_table_scene(1000 + static_cast<std::uint64_t>(s));
  scene::SceneOptions opt;
  // SQPOSE_EVAL_SUPPORT_PRIOR=1: with the support-plane prior (off by default, as in the
  // daemon: firmware_app config.hpp).
  if (const char* prior = std::getenv("SQPOSE_EVAL_SUPPORT_PRIOR")) opt.use_support_prior = std::atoi(prior) != 0;
  auto cloud = scene::depth_to_points(ts.frame.depth, ts.frame.width, ts.frame.height,
                                      intrinsics_of(ts.camera), opt, ws());
  ASSERT_TRUE(cloud);
  scene::SceneResult res;
  ASSERT_TRUE(scene::analyse_scene(*cloud, opt, ws(), res).ok());
  ASSERT_TRUE(res.has_plane) << "scene " << s;
  // The plane found is the table.
  EXPECT_GT(res.plane.n.dot(ts.scene.table.n), std::cos(2.0 * 3.14159 / 180)) << "scene " << s;
  EXPECT_NEAR(res.plane.d, ts.scene.table.d, 0.01) << "scene " << s;

  const std::size_t n = ts.frame.depth.size();
  const TruthFrame t = truth_frame(ts);
  const int no = static_cast<int>(ts.scene.objects.size());
  const synth::SegmentationScore sc = synth::score_segmentation(
      t.truth, no, cluster_labels(n), static_cast<int>(res.objects.size()), opt.min_cluster_points);
  tally.objects += sc.objects;
  tally.found += sc.found;
  tally.over += sc.over_segmented;
  tally.under += sc.under_segmented;
  tally.spurious += sc.spurious;
  for (int k = 0; k < no; ++k) {
    const int c = sc.match[static_cast<std::size_t>(k)];
    if (c < 0) continue;
    const scene::SceneObject& obj = res.objects[static_cast<std::size_t>(c)];
    if (!obj.fitted) continue;
    // The object-only fit: the true pixels of the same object in the same frame.
    std::vector<Vec3f> alone;
    for (std::size_t i = 0; i < n; ++i)
      if (t.truth[i] == k) alone.push_back(t.pts[i]);
    // The multi-scale fit with one start (the scene's fit before the frame's hull): the
    // view fit's hull on these pixels would take the neighbours in front for free space.
    auto r = fit_multiscale(alone, MultiscaleOptions{}, fit_ws);
    if (!r) continue;
    // The scene's cluster through the view fit, blind to occlusion.
    auto b = fit_multiscale(PointSpan(ws().cluster_points + obj.first, obj.points), view_options(), fit_ws);
    if (!b) continue;
    auto same = perfectly_segmented_fit(t, k, alone, opt, res, fit_ws);
    if (!same) continue;
    const Superquadric& gt = ts.scene.objects[static_cast<std::size_t>(k)];
    tally.scene_err.push_back(eval::evaluate(obj.fit.superquadric, gt));
    tally.alone_err.push_back(eval::evaluate(r->superquadric, gt));
    tally.blind_err.push_back(eval::evaluate(b->superquadric, gt));
    tally.same_err.push_back(eval::evaluate(same->superquadric, gt));
    if (dump)
      std::fprintf(dump, "%d %d %.6f %.4f %.5f %.6f\n", s, k, 1e3 * tally.scene_err.back().centroid_m,
                   tally.scene_err.back().axis_deg, tally.scene_err.back().iou, 1e3 * tally.same_err.back().centroid_m);
    eval::ObjectError isolated;
    if (render_alone && fit_rendered_alone(ts, gt, s, fit_ws, isolated)) tally.isolated_err.push_back(isolated);
  }
}

/// The tally's table: segmentation counts, then each fit's errors over all scenes and over
/// the first `first_objects` (the first scenes' objects).
void print_tally(const SyntheticTally& t, int scenes, int first_scenes, std::size_t first_objects) {
  std::printf("synthetic: %zu objects in %d scenes, found %zu (%.1f %%), over %zu, under %zu, spurious %zu\n",
              t.objects, scenes, t.found, 100.0 * double(t.found) / double(t.objects), t.over, t.under, t.spurious);
  std::printf(" all %d scenes (%zu fitted objects):\n", scenes, t.scene_err.size());
  print_summary("scene fit:", t.scene_err);
  print_summary("alone fit:", t.alone_err);
  print_summary("blind hull:", t.blind_err);
  print_summary("same fit, true pixels:", t.same_err);
  std::printf(" the first %d scenes (%zu fitted objects):\n", first_scenes, first_objects);
  const auto first = [&](const std::vector<eval::ObjectError>& e) {
    return std::vector<eval::ObjectError>(e.begin(), e.begin() + static_cast<long>(first_objects));
  };
  print_summary("scene fit:", first(t.scene_err));
  print_summary("alone fit:", first(t.alone_err));
  print_summary("same fit, true pixels:", first(t.same_err));
  if (!t.isolated_err.empty()) print_summary("rendered alone (view):", t.isolated_err);
}

// 48 scenes: the fit's outcome is sensitive to small changes of its input (the same
// points in another order move single objects by centimetres), so medians over a dozen
// scenes move by a tenth of a millimetre from noise alone. Under an emulator (the cross
// builds' tests, ~70 times slower) only the first 12 scenes run, with the same assertions
// (they hold there too, docs/deploy.md); the host suite runs all 48. SQPOSE_EVAL_SCENES=N
// (N >= 12) runs N scenes instead, to measure a change on more objects than the suite's.
// The assertions then apply to those N but their bounds are the 48 scenes' (on 192 some
// fail, docs/scene.md), so a run of more scenes is a measurement, not the suite's test.
TEST(SceneSynthetic, ObjectsAreFoundAndFittedAsWellAsAlone) {
  constexpr int kFirst = 12;
  const char* env_scenes = std::getenv("SQPOSE_EVAL_SCENES");
  const int kScenes = test::emulated() ? kFirst : env_scenes ? std::max(kFirst, std::atoi(env_scenes)) : 48;
  if (test::emulated()) std::printf("emulated (SQPOSE_EMULATED): the first %d scenes only\n", kScenes);
  SyntheticTally t;
  std::size_t first_objects = 0;
  auto fit_ws = std::make_unique<FitWorkspace>();
  // SQPOSE_EVAL_DUMP=FILE writes each scene fit's errors (scene, object, centroid mm,
  // axis deg, IoU) and the same fit's on the true pixels (centroid mm), for paired
  // comparisons of two builds.
  const char* dump_path = std::getenv("SQPOSE_EVAL_DUMP");
  std::FILE* dump = dump_path ? std::fopen(dump_path, "w") : nullptr;
  if (dump_path && !dump) ADD_FAILURE() << "SQPOSE_EVAL_DUMP: cannot write " << dump_path;
  for (int s = 0; s < kScenes; ++s) {
    // The first scenes' objects are also rendered alone; printed only, so not under qemu,
    // where the render costs a second an object.
    evaluate_scene(s, s < kFirst && !test::emulated(), dump, *fit_ws, t);
    if (HasFatalFailure()) break;
    if (s + 1 == kFirst) first_objects = t.scene_err.size();
  }
  if (dump) std::fclose(dump);
  ASSERT_FALSE(HasFatalFailure());
  print_tally(t, kScenes, kFirst, first_objects);
  const eval::Summary sc = eval::summarise(t.scene_err), al = eval::summarise(t.alone_err);
  RecordProperty("found_fraction", std::to_string(double(t.found) / double(t.objects)));
  RecordProperty("scene_centroid_mm", std::to_string(sc.median_centroid_mm));
  RecordProperty("scene_iou", std::to_string(sc.median_iou));
  RecordProperty("alone_centroid_mm", std::to_string(al.median_centroid_mm));
  RecordProperty("alone_iou", std::to_string(al.median_iou));
  RecordProperty("same_fit_true_pixels_centroid_mm", std::to_string(eval::summarise(t.same_err).median_centroid_mm));
  RecordProperty("rendered_alone_centroid_mm", std::to_string(eval::summarise(t.isolated_err).median_centroid_mm));
  // The bounds: regression guards with a margin over what docs/scene.md reports (all but
  // one pair of touching objects found; the scene fit at least level with the true
  // pixels' one-start fit and far ahead of the occlusion-blind one).
  auto p75 = [](const std::vector<eval::ObjectError>& e) { return centroid_quantile_mm(e, 0.75); };
  EXPECT_GE(double(t.found) / double(t.objects), 0.95);
  EXPECT_LE(t.under, 1u);
  EXPECT_LE(sc.median_centroid_mm, al.median_centroid_mm + 0.1);
  EXPECT_LE(p75(t.scene_err), p75(t.alone_err));
  EXPECT_LT(sc.median_axis_deg, 1.0);
  EXPECT_GE(sc.median_iou, al.median_iou - 0.003);
  // Against what perfect segmentation would give: level at the median (a margin for the
  // medians' noise, and for aarch64's fused multiply-adds) and in IoU, within 0.6 mm at
  // p75 (the widest gap of four blocks of 48 scenes, and 0.1 mm).
  const eval::Summary same = eval::summarise(t.same_err);
  EXPECT_LE(sc.median_centroid_mm, same.median_centroid_mm + 0.15);
  EXPECT_LE(p75(t.scene_err), p75(t.same_err) + 0.6);
  EXPECT_GE(sc.median_iou, same.median_iou - 0.003);
  // Occlusion matters: the hull that takes the neighbours in front for free space cuts.
  EXPECT_LT(p75(t.scene_err), 0.5 * p75(t.blind_err));
  EXPECT_EQ(t.scene_err.size(), t.found);  // every found object was fitted
}

// The grow band (hysteresis below the object band) gives the clusters back most of their
// objects' lowest pixels, and takes next to nothing from the table.
TEST(SceneSynthetic, TheGrowBandKeepsTheLowestPixelsNotTheTable) {
  std::size_t low[2] = {}, low_kept[2] = {}, cluster[2] = {}, table_in[2] = {};
  for (int s = 0; s < 6; ++s) {
    const synth::TableScene ts = synth::make_table_scene(1000 + static_cast<std::uint64_t>(s));
    for (int g = 0; g < 2; ++g) {
      scene::SceneOptions opt;
      if (g == 0) opt.grow_steps = 0;
      auto cloud = scene::depth_to_points(ts.frame.depth, ts.frame.width, ts.frame.height,
                                          intrinsics_of(ts.camera), opt, ws());
      ASSERT_TRUE(cloud);
      scene::SceneResult res;
      ASSERT_TRUE(scene::analyse_scene(*cloud, opt, ws(), res).ok());
      for (std::size_t i = 0; i < ts.frame.depth.size(); ++i) {
        const float z = ws().points[i].z();
        const bool object = ts.frame.label[i] >= synth::object_label(0);
        const bool below_band = ws().height[i] <= opt.object_height_a + opt.object_height_b * z * z;
        if (object && below_band) {
          ++low[g];
          low_kept[g] += ws().label[i] >= 0;
        }
        if (ws().label[i] >= 0) {
          ++cluster[g];
          table_in[g] += ts.frame.label[i] == synth::label_table;
        }
      }
    }
  }
  const double kept0 = double(low_kept[0]) / double(low[0]), kept1 = double(low_kept[1]) / double(low[1]);
  const double leak0 = double(table_in[0]) / double(cluster[0]), leak1 = double(table_in[1]) / double(cluster[1]);
  std::printf("object pixels below the object band kept: %.1f %% without the grow band, %.1f %% with; "
              "table pixels in the clusters: %.3f %% / %.3f %%\n",
              100 * kept0, 100 * kept1, 100 * leak0, 100 * leak1);
  EXPECT_GT(kept1, kept0 + 0.3);
  EXPECT_LT(leak1, 0.005);
}

std::string shared(const char* rel) { return std::string(SQPOSE_SHARED_DATA) + "/" + rel; }

TEST(SceneReal, OsdObjectsAreFound) {
  const char* files[] = {"learn0", "test0", "test16", "test20", "test31", "test36", "test40", "learn33", "test50"};
  if (!std::filesystem::exists(shared("mosd/test0.pcd")))
    GTEST_SKIP() << "the real captures are absent (SQPOSE_REAL_DATA_DIR): " << shared("mosd");
  std::size_t objects = 0, found = 0, over = 0, under = 0, spurious = 0;
  for (const char* f : files) {
    const std::string path = shared("mosd/") + f + ".pcd";
    auto c = io::read_cloud(path);
    ASSERT_TRUE(c) << test::text(c.error());
    ASSERT_TRUE(c->organised());
    const scene::OrganisedCloud cloud{c->points, static_cast<int>(c->width), static_cast<int>(c->height)};
    scene::SceneResult res;
    ASSERT_TRUE(scene::analyse_scene(cloud, scene::SceneOptions{}, ws(), res).ok());
    ASSERT_TRUE(res.has_plane) << f;
    const std::size_t n = c->points.size();
    std::vector<int> truth(n, -1);
    int no = 0;
    for (std::size_t i = 0; i < n; ++i)
      if (c->labels[i] >= 20) {
        truth[i] = static_cast<int>(c->labels[i] / 10) - 2;
        no = std::max(no, truth[i] + 1);
      }
    const synth::SegmentationScore sc =
        synth::score_segmentation(truth, no, cluster_labels(n), static_cast<int>(res.objects.size()), 1);
    std::printf("  %-8s objects %zu found %zu over %zu under %zu spurious %zu (clusters %zu, %zu joined another)\n",
                f, sc.objects, sc.found, sc.over_segmented, sc.under_segmented, sc.spurious, own_objects(res),
                res.objects.size() - own_objects(res));
    objects += sc.objects;
    found += sc.found;
    over += sc.over_segmented;
    under += sc.under_segmented;
    spurious += sc.spurious;
  }
  std::printf("OSD: %zu objects, found %zu (%.1f %%), over-segmented %zu, under-segmented %zu, spurious %zu\n",
              objects, found, 100.0 * double(found) / double(objects), over, under, spurious);
  RecordProperty("osd_found_fraction", std::to_string(double(found) / double(objects)));
  RecordProperty("osd_over", std::to_string(over));
  RecordProperty("osd_under", std::to_string(under));
  // The known over-segmentations: learn33's mug handle and a bowl's inside (test50's
  // fragment of the lying can lies inside the can's solid and joins it:
  // SceneOptions::part_fraction). The crease parameters were chosen on these same scenes.
  EXPECT_GE(double(found) / double(objects), 0.95);
  EXPECT_LE(under, 1u);
  EXPECT_LE(over, 3u);
}

// Real frames have no true solids, but an object standing on the table shows its top:
// the fitted solid's highest point against the 99th percentile of its cluster's heights
// above the plane. The fits that reach through the table (most of them on real frames)
// keep their top when they rest on it (SceneOptions::rest_max_gap) and would be pushed up
// by as much if they were only lifted out of it.
TEST(SceneReal, StandingObjectsKeepTheTopTheirPixelsShow) {
  const char* files[] = {"mosd/learn0",  "mosd/test0",  "mosd/test16", "mosd/test20",
                         "mosd/test31",  "mosd/test36", "mosd/test40", "mosd/learn33",
                         "mosd/test50",  "pcl_test/milk_cartoon_all_small_clorox"};
  if (!std::filesystem::exists(shared("mosd/test0.pcd")) ||
      !std::filesystem::exists(shared("pcl_test/milk_cartoon_all_small_clorox.pcd")))
    GTEST_SKIP() << "the real captures are absent (SQPOSE_REAL_DATA_DIR): " << shared("");
  std::vector<double> rested, lifted;  // |fitted top - visible top| (mm)
  for (const char* f : files) {
    auto c = io::read_cloud(shared(f) + ".pcd");
    ASSERT_TRUE(c) << test::text(c.error());
    const scene::OrganisedCloud cloud{c->points, static_cast<int>(c->width), static_cast<int>(c->height)};
    for (int mode = 0; mode < 2; ++mode) {
      scene::SceneOptions opt;
      if (mode == 1) opt.rest_max_gap = 0.0;  // lifted only
      scene::SceneResult res;
      ASSERT_TRUE(scene::analyse_scene(cloud, opt, ws(), res).ok());
      ASSERT_TRUE(res.has_plane) << f;
      const SupportPlane plane{res.plane.n.normalized(), res.plane.d / res.plane.n.norm()};
      for (const scene::SceneObject& o : res.objects) {
        if (!o.fitted || o.part_of >= 0 || !(o.base_height < opt.support_contact)) continue;
        std::vector<double> h(o.points);
        for (std::size_t i = 0; i < o.points; ++i) h[i] = plane.height(ws().cluster_points[o.first + i].cast<double>());
        std::sort(h.begin(), h.end());
        const double visible_top = h[h.size() * 99 / 100];
        const double top = o.fit.superquadric.support(plane.normal) + plane.d;
        (mode == 0 ? rested : lifted).push_back(1e3 * std::abs(top - visible_top));
      }
    }
  }
  ASSERT_EQ(rested.size(), lifted.size());
  ASSERT_GE(rested.size(), 20u);
  auto q = [](std::vector<double> v, double f) {
    std::sort(v.begin(), v.end());
    return v[static_cast<std::size_t>(f * static_cast<double>(v.size() - 1) + 0.5)];
  };
  std::printf("standing objects' fitted top against their pixels' (99th percentile height), %zu objects:\n"
              "  rested on the table: median %.1f mm, p75 %.1f, p90 %.1f\n"
              "  only lifted:         median %.1f mm, p75 %.1f, p90 %.1f\n",
              rested.size(), q(rested, 0.5), q(rested, 0.75), q(rested, 0.9), q(lifted, 0.5), q(lifted, 0.75),
              q(lifted, 0.9));
  // The worst, rested or not (docs/scene.md): learn33's mug, fitted too tall (its handle
  // split off), and the milk carton, whose gable top a superquadric cannot follow.
  EXPECT_LT(q(rested, 0.5), 3.0);
  EXPECT_LT(q(rested, 0.75), 5.0);
  EXPECT_LT(q(rested, 0.75), q(lifted, 0.75));
}

TEST(SceneReal, MilkCloroxSceneFindsTheCartonAndTheTwoBottles) {
  const std::string scene_path = shared("pcl_test/milk_cartoon_all_small_clorox.pcd");
  const std::string milk_path = shared("pcl_test/milk.pcd");
  if (!std::filesystem::exists(scene_path) || !std::filesystem::exists(milk_path))
    GTEST_SKIP() << "the real captures are absent (SQPOSE_REAL_DATA_DIR): " << scene_path;
  auto c = io::read_cloud(scene_path);
  auto milk = io::read_cloud(milk_path);
  ASSERT_TRUE(c) << test::text(c.error());
  ASSERT_TRUE(milk) << test::text(milk.error());
  const scene::OrganisedCloud cloud{c->points, static_cast<int>(c->width), static_cast<int>(c->height)};
  scene::SceneResult res;
  ASSERT_TRUE(scene::analyse_scene(cloud, scene::SceneOptions{}, ws(), res).ok());
  ASSERT_TRUE(res.has_plane);
  EXPECT_GT(res.plane.inliers, 150000u);  // the carpet fills most of the frame
  // milk.pcd is the carton cut out of this very frame: its points mark the truth.
  auto key = [](const Vec3f& p) {
    std::uint32_t b[3];
    std::memcpy(b, p.data(), sizeof b);
    return (std::uint64_t{b[0]} * 0x9E3779B97F4A7C15ull) ^ (std::uint64_t{b[1]} * 0xC2B2AE3D27D4EB4Full) ^ b[2];
  };
  std::unordered_set<std::uint64_t> carton;
  for (const Vec3f& p : milk->points) carton.insert(key(p));
  std::vector<int> truth(c->points.size(), -1);
  std::size_t marked = 0;
  for (std::size_t i = 0; i < truth.size(); ++i)
    if (is_finite(c->points[i]) && carton.count(key(c->points[i]))) {
      truth[i] = 0;
      ++marked;
    }
  EXPECT_GT(marked, milk->points.size() * 9 / 10);
  const synth::SegmentationScore sc = synth::score_segmentation(
      truth, 1, cluster_labels(c->points.size()), static_cast<int>(res.objects.size()), 1);
  EXPECT_EQ(sc.found, 1u) << "the milk carton";
  // The carton, the detergent and the Clorox bottle: three clusters of > 8000 points, all
  // fitted, each standing on the carpet (lowest point within 3 cm of the plane).
  std::size_t big = 0;
  for (const scene::SceneObject& o : res.objects)
    if (o.points > 8000) {
      ++big;
      EXPECT_TRUE(o.fitted);
      EXPECT_LT(o.base_height, 0.03);
      EXPECT_GT(o.top_height, 0.15);
    }
  EXPECT_EQ(big, 3u);
  std::printf("milk scene: %zu objects (%zu of > 8000 points; %zu clusters joined another), carton found: %s\n",
              own_objects(res), big, res.objects.size() - own_objects(res), sc.found ? "yes" : "no");
}

}  // namespace
}  // namespace sqpose
