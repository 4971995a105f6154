// SPDX-License-Identifier: BSD-3-Clause
// Accuracy metrics of a superquadric fit against ground truth: centre error, principal-axis
// angle and volumetric IoU (a deterministic regular-grid estimate, ~1e-2 exact at grid 48),
// and a median summary over many objects.
#pragma once

#include <span>

#include "sqpose/core/superquadric/superquadric.hpp"

namespace sqpose::eval {

/// |t_fit - t_truth| (cloud units, metres for Kinect data).
double centroid_error(const Superquadric& fit, const Superquadric& truth);

/// The angle (degrees, 0..90, sign-invariant) between the axes of largest semi-axis of the
/// two superquadrics.
double principal_axis_error_deg(const Superquadric& fit, const Superquadric& truth);

/// Volume intersection over union of the two solids, counted on the centres of a
/// grid x grid x grid lattice over the union of their world bounding boxes. Deterministic;
/// 1 for identical solids, 0 for disjoint ones.
double volume_iou(const Superquadric& a, const Superquadric& b, int grid = 48);

/// The three errors of one fitted object.
struct ObjectError {
  double centroid_m = 0.0;
  double axis_deg = 0.0;
  double iou = 0.0;
};

/// All three metrics of a fit.
ObjectError evaluate(const Superquadric& fit, const Superquadric& truth, int grid = 48);

/// Medians over a set of objects (NaN for an empty set).
struct Summary {
  double median_centroid_mm = 0.0;
  double median_axis_deg = 0.0;
  double median_iou = 0.0;
  double frac_iou_ge_05 = 0.0;  ///< fraction of objects with IoU >= 0.5
};

/// Summarises per-object errors.
Summary summarise(std::span<const ObjectError> errors);

/// The median of the values (mean of the middle two for an even count; NaN if empty).
double median(std::span<const double> values);

}  // namespace sqpose::eval
