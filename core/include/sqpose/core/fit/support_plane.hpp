// SPDX-License-Identifier: BSD-3-Clause
// The support-plane prior: an object standing on a table rests on it and does not pass
// below it. The scene pipeline finds the plane; the multi-scale fit takes it as a prior
// (MultiscaleOptions::support) through the gap below, the signed height of the
// superquadric's lowest point above the plane.
#pragma once

#include <Eigen/Core>

#include "sqpose/core/superquadric/superquadric.hpp"
#include "sqpose/core/types.hpp"

namespace sqpose {

/// The plane n . p + d = 0 (cloud units), n the unit normal pointing to the side the
/// object stands on.
struct SupportPlane {
  Vec3d normal = Vec3d::UnitZ();
  double d = 0.0;
  /// Signed distance of p above the plane.
  double height(const Vec3d& p) const { return normal.dot(p) + d; }
};

/// The tangent-space gradient the fits use: d/d(a1, a2, a3, e1, e2, w, t) with the
/// rotation perturbed as R <- R Exp(w) and the translation as t <- t + dt.
using FitGradient = Eigen::Matrix<double, 11, 1>;

/// The height of the superquadric's lowest point above the plane,
/// n . t + d - h(R^T n) with h its support function (support_local): 0 when it rests on
/// the plane, negative when it passes below. Exact for e1, e2 <= 1.
double support_gap(const Superquadric& sq, const SupportPlane& plane);

/// The same, and its gradient (forward-mode, Dual<8>).
double support_gap(const Superquadric& sq, const SupportPlane& plane, FitGradient& gradient);

/// Nothing passes below the support: when sq does (support_gap < 0) it is moved along the
/// plane's normal until it rests on it. Returns how far it moved (0: it did not pass below).
double lift_onto(Superquadric& sq, const SupportPlane& plane);

/// An object that stands on the support rests on it, its top where the fit put it: when
/// sq floats above the plane (10^-6 of its largest semi-axis < support_gap < max_gap) or
/// passes below it, and one of its axes lies within the angle whose cosine is min_cos of
/// the plane's normal, that semi-axis grows (shrinks) and the centre moves down (up)
/// along the normal, half the gap each, so the top stays and the bottom meets the plane;
/// then sq is moved along the normal onto the plane exactly (the half-and-half split is
/// exact for an upright axis, close for a tilted one). A semi-axis never shrinks below
/// half of itself: a solid that would is left as it is (lift_onto's case). A solid fitted
/// to what the camera saw of an object often stops short of the table or reaches through
/// it: the pixels nearest the table are the noisiest and the first the segmentation gives
/// up or takes from the table. Returns the |gap| it closed (0: sq was left as it is).
double rest_on(Superquadric& sq, const SupportPlane& plane, double max_gap, double min_cos);

}  // namespace sqpose
