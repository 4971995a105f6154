// SPDX-License-Identifier: BSD-3-Clause
// Accuracy of the classic and multi-scale fits against ground truth on the project's
// Kinect-like renders, and plausibility on the real PCL milk carton. The thresholds are
// regression guards a little looser than the measured values (docs/fitting.md).
#include <gtest/gtest.h>

#include <algorithm>
#include <cstdio>
#include <filesystem>
#include <memory>
#include <vector>

#include "sqpose/core/fit/superquadric_fit.hpp"
#include "sqpose/io/cloud_io.hpp"
#include "sqpose/synth/metrics.hpp"
#include "sqpose/synth/sample.hpp"
#include "status_assert.hpp"
#include "test_env.hpp"

namespace sqpose {
namespace {

/// The sets' size: 24 objects; 12 under qemu (SQPOSE_EMULATED), where rendering and fitting
/// one costs seconds. The same assertions hold on the first 12 (not the support-plane
/// test's, which keeps its 24).
int set_size() {
  if (!test::emulated()) return 24;
  std::printf("emulated (SQPOSE_EMULATED): the first 12 objects of each set only\n");
  return 12;
}

struct Scores {
  eval::Summary summary;
  double mean_used_fraction = 0;
};

template <typename Fit>
Scores score(const std::vector<synth::ObjectSample>& set, Fit fit) {
  std::vector<eval::ObjectError> errors;
  double used = 0;
  for (const auto& s : set) {
    auto r = fit(s.points);
    EXPECT_TRUE(r) << "seed " << s.seed;
    if (!r) continue;
    errors.push_back(eval::evaluate(r->superquadric, s.truth));
    used += static_cast<double>(r->points_used) / static_cast<double>(r->points_finite);
  }
  return {eval::summarise(errors), used / static_cast<double>(set.size())};
}

class FitAccuracy : public ::testing::Test {
 protected:
  std::unique_ptr<FitWorkspace> ws_ = std::make_unique<FitWorkspace>();
  auto multiscale() {
    return [this](PointSpan p) { return fit_multiscale(p, MultiscaleOptions{}, *ws_); };
  }
  auto classic() {
    return [this](PointSpan p) { return fit_classic(p, ClassicOptions{}, *ws_); };
  }
};

TEST_F(FitAccuracy, CleanRendersAreRecoveredFromFewPoints) {
  // Sensor noise, quantisation, shadows and grazing dropout, but clean segmentation and
  // no flying pixels.
  synth::SampleOptions o;
  o.imperfect_segmentation = false;
  o.camera.flying_pixels = false;
  const auto set = synth::make_object_set(set_size(), 11, o);
  const Scores m = score(set, multiscale());
  RecordProperty("median_centroid_mm", std::to_string(m.summary.median_centroid_mm));
  RecordProperty("median_iou", std::to_string(m.summary.median_iou));
  EXPECT_LT(m.summary.median_centroid_mm, 5.0);
  EXPECT_LT(m.summary.median_axis_deg, 1.0);
  EXPECT_GT(m.summary.median_iou, 0.85);
  EXPECT_LT(m.mean_used_fraction, 0.15);  // the paper: ~1 % at 15k points
  const Scores c = score(set, classic());
  // On clean data the multi-scale fit is no worse than the full-cloud one.
  EXPECT_LE(m.summary.median_centroid_mm, c.summary.median_centroid_mm * 1.1);
}

TEST_F(FitAccuracy, StandardSetIsRecoveredDespiteFlyingPixelsAndBleeding) {
  // The standard set: flying pixels and imperfect segmentation (about 3 % of the points
  // up to 45 cm from the object). Solina's least squares follows them; the multi-scale
  // default (count-weighted voxels, Cauchy loss) does not.
  const auto set = synth::make_object_set(set_size(), 12);
  const Scores m = score(set, multiscale());
  const Scores c = score(set, classic());
  RecordProperty("multiscale_centroid_mm", std::to_string(m.summary.median_centroid_mm));
  RecordProperty("multiscale_axis_deg", std::to_string(m.summary.median_axis_deg));
  RecordProperty("multiscale_iou", std::to_string(m.summary.median_iou));
  RecordProperty("multiscale_frac", std::to_string(m.summary.frac_iou_ge_05));
  RecordProperty("classic_centroid_mm", std::to_string(c.summary.median_centroid_mm));
  RecordProperty("classic_iou", std::to_string(c.summary.median_iou));
  EXPECT_LT(m.summary.median_centroid_mm, 5.0);
  EXPECT_LT(m.summary.median_axis_deg, 1.0);
  EXPECT_GT(m.summary.median_iou, 0.85);
  EXPECT_GE(m.summary.frac_iou_ge_05, 0.6);
  // The bar: at least as accurate as the full-cloud fit (within 10 %).
  EXPECT_LE(m.summary.median_centroid_mm, 1.1 * c.summary.median_centroid_mm);
  EXPECT_GE(m.summary.median_iou, 0.9 * c.summary.median_iou);
  EXPECT_LT(m.mean_used_fraction, 0.15);
}

TEST_F(FitAccuracy, SupportPlanePriorRestsObjectsOnTheTableAndImprovesTheFit) {
  // The same standard set, told the table it stands on (as the scene pipeline will).
  const auto set = synth::make_object_set(24, 12);  // 24 under qemu too (12 fail the IoU fraction)
  std::vector<eval::ObjectError> with, without;
  double worst_gap = 0.0, lowest_gap = 0.0;
  for (const auto& s : set) {
    const SupportPlane table{s.table.n, s.table.d};
    MultiscaleOptions o;
    o.support = {true, table, 1.0};
    auto r = fit_multiscale(s.points, o, *ws_);
    auto f = fit_multiscale(s.points, {}, *ws_);
    ASSERT_TRUE(r && f) << "seed " << s.seed;
    with.push_back(eval::evaluate(r->superquadric, s.truth));
    without.push_back(eval::evaluate(f->superquadric, s.truth));
    const double gap = support_gap(r->superquadric, table);
    worst_gap = std::max(worst_gap, std::abs(gap));
    lowest_gap = std::min(lowest_gap, gap);
  }
  const auto m = eval::summarise(with), f = eval::summarise(without);
  RecordProperty("prior_centroid_mm", std::to_string(m.median_centroid_mm));
  RecordProperty("prior_iou", std::to_string(m.median_iou));
  RecordProperty("prior_frac", std::to_string(m.frac_iou_ge_05));
  EXPECT_GE(lowest_gap, -1e-9);  // never below the table
  EXPECT_LT(worst_gap, 2e-3);    // resting on it
  EXPECT_LT(m.median_centroid_mm, f.median_centroid_mm);
  EXPECT_GE(m.median_iou, f.median_iou);
  EXPECT_GE(m.frac_iou_ge_05, f.frac_iou_ge_05);
}

TEST_F(FitAccuracy, VisualHullKeepsTheHiddenSideFromBallooning) {
  // The standard set and the same with 5 % uniform outliers: the view fit (the visual hull
  // of the one view added, sqpose fit's default) against the multi-scale fit alone.
  const auto set = synth::make_object_set(set_size(), 12);
  auto noisy = set;
  for (auto& s : noisy) synth::add_uniform_outliers(s, 0.05, s.seed);
  auto view = [this](PointSpan p) { return fit_multiscale(p, view_options(), *ws_); };
  const Scores v = score(set, view), m = score(set, multiscale());
  const Scores vo = score(noisy, view), mo = score(noisy, multiscale());
  RecordProperty("view_centroid_mm", std::to_string(v.summary.median_centroid_mm));
  RecordProperty("view_frac", std::to_string(v.summary.frac_iou_ge_05));
  RecordProperty("view_outliers_centroid_mm", std::to_string(vo.summary.median_centroid_mm));
  EXPECT_LT(v.summary.median_centroid_mm, 1.5);
  EXPECT_GT(v.summary.median_iou, 0.95);
  EXPECT_GE(v.summary.frac_iou_ge_05, 0.95);
  EXPECT_GT(v.summary.frac_iou_ge_05, m.summary.frac_iou_ge_05);
  EXPECT_LT(vo.summary.median_centroid_mm, 0.5 * mo.summary.median_centroid_mm);
  EXPECT_GT(vo.summary.frac_iou_ge_05, mo.summary.frac_iou_ge_05);
}

TEST_F(FitAccuracy, RealMilkCartonGivesABoxLikeSolidAtTheCloud) {
  const std::string path = std::string(SQPOSE_SHARED_DATA) + "/pcl_test/milk.pcd";
  if (!std::filesystem::exists(path))
    GTEST_SKIP() << "the real captures are absent (SQPOSE_REAL_DATA_DIR): " << path;
  auto cloud = io::read_pcd(path);
  ASSERT_TRUE(cloud) << test::text(cloud.error());
  auto r = fit_multiscale(cloud->points, MultiscaleOptions{}, *ws_);
  ASSERT_TRUE(r);
  const Superquadric& sq = r->superquadric;
  Vec3d lo = Vec3d::Constant(1e9), hi = -lo;
  for (const auto& p : cloud->points) {
    lo = lo.cwiseMin(p.cast<double>());
    hi = hi.cwiseMax(p.cast<double>());
  }
  EXPECT_LT(sq.e1, 0.6);  // box-like: square profiles
  EXPECT_LT(sq.e2, 0.6);
  // A half-gallon carton is about 95 x 95 x 250 mm with its gable.
  Vec3d size = 2.0 * sq.a;
  std::sort(size.data(), size.data() + 3);
  EXPECT_GT(size[0], 0.060);
  EXPECT_LT(size[1], 0.130);
  EXPECT_GT(size[2], 0.200);
  EXPECT_LT(size[2], 0.320);
  EXPECT_TRUE((sq.t.array() > lo.array() - 0.05).all() && (sq.t.array() < hi.array() + 0.05).all());
  EXPECT_LT(r->points_used, cloud->points.size() / 10);
  RecordProperty("size_mm", std::to_string(2000 * sq.a.x()) + " x " + std::to_string(2000 * sq.a.y()) +
                                " x " + std::to_string(2000 * sq.a.z()));
}

}  // namespace
}  // namespace sqpose
