// SPDX-License-Identifier: BSD-3-Clause
// Accuracy of the classic and multi-scale fits against ground truth on the project's
// Kinect-like renders, and plausibility on the real PCL milk carton. The thresholds are
// regression guards set from measured values (see docs/fitting.md), not the targets of
// the issues: the standard set (flying pixels, imperfect segmentation) is still far
// from fitted well.
#include <gtest/gtest.h>

#include <filesystem>
#include <memory>
#include <vector>

#include "sqpose/core/fit/superquadric_fit.hpp"
#include "sqpose/io/cloud_io.hpp"
#include "sqpose/synth/metrics.hpp"
#include "sqpose/synth/sample.hpp"

namespace sqpose {
namespace {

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
  const auto set = synth::make_object_set(24, 11, o);
  const Scores m = score(set, multiscale());
  RecordProperty("median_centroid_mm", std::to_string(m.summary.median_centroid_mm));
  RecordProperty("median_iou", std::to_string(m.summary.median_iou));
  EXPECT_LT(m.summary.median_centroid_mm, 15.0);
  EXPECT_LT(m.summary.median_axis_deg, 2.0);
  EXPECT_GT(m.summary.median_iou, 0.6);
  EXPECT_LT(m.mean_used_fraction, 0.15);  // the paper: ~1 % at 15k points
  const Scores c = score(set, classic());
  // On clean data the multi-scale fit is no worse than the full-cloud one.
  EXPECT_LE(m.summary.median_centroid_mm, c.summary.median_centroid_mm * 1.1);
}

TEST_F(FitAccuracy, StandardSetMultiscaleStaysNearTheClassicFit) {
  const auto set = synth::make_object_set(24, 12);
  const Scores m = score(set, multiscale());
  const Scores c = score(set, classic());
  RecordProperty("multiscale_centroid_mm", std::to_string(m.summary.median_centroid_mm));
  RecordProperty("classic_centroid_mm", std::to_string(c.summary.median_centroid_mm));
  // Regression guards (measured: both around 70-90 mm; see docs/fitting.md).
  EXPECT_LT(m.summary.median_centroid_mm, 1.5 * c.summary.median_centroid_mm + 5.0);
  EXPECT_LT(m.summary.median_centroid_mm, 150.0);
}

TEST_F(FitAccuracy, RealMilkCartonGivesABoxLikeSolidAtTheCloud) {
  const std::string path = std::string(SQPOSE_SHARED_DATA) + "/pcl_test/milk.pcd";
  if (!std::filesystem::exists(path)) GTEST_SKIP() << "../shared/data/real not present: " << path;
  auto cloud = io::read_pcd(path);
  ASSERT_TRUE(cloud) << cloud.error();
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
  EXPECT_TRUE((sq.t.array() > lo.array() - 0.05).all() && (sq.t.array() < hi.array() + 0.05).all());
  EXPECT_LT(r->points_used, cloud->points.size() / 10);
  RecordProperty("size_mm", std::to_string(2000 * sq.a.x()) + " x " + std::to_string(2000 * sq.a.y()) +
                                " x " + std::to_string(2000 * sq.a.z()));
}

}  // namespace
}  // namespace sqpose
