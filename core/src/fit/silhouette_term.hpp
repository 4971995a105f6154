// SPDX-License-Identifier: BSD-3-Clause
// The silhouette residuals of the multi-scale fit (MultiscaleOptions::silhouette): fixed
// sample points of the solid's surface, each costing its direction's distance outside the
// cloud's silhouette (silhouette.hpp) and, with free space, how far it lies nearer than
// what the camera saw there.
#pragma once

#include "parameters.hpp"
#include "sqpose/core/fit/silhouette.hpp"

namespace sqpose::fit {

/// The silhouette residuals (silhouette.hpp) in normalised units: lambda * D / scale at
/// each of kSilSamples fixed surface points, D the field's distance (cloud units) of the
/// point's direction outside the silhouette.
struct SilhouetteTerm {
  const SilhouetteField* field = nullptr;
  Vec3d offset = Vec3d::Zero();  ///< cloud point = offset + scale * normalised point
  double scale = 1.0;
  double lambda = 0.0;
  /// Free space in front (>= 0: on): a sample inside the silhouette more than this
  /// (cloud units) nearer than the field's nearest_depth() adds lambda * the excess / scale.
  double front_margin = -1.0;
};

constexpr int kSilEta = 6, kSilOmega = 12, kSilSamples = kSilEta * kSilOmega;

/// Adds the silhouette residuals' 0.5 sum r^2 to cost and their normal equations to jtj
/// and jtr (tangent-space Jacobian as the kernels'). Returns silhouette_sum().
double silhouette_accumulate(const Vector& x, const SilhouetteTerm& term, Matrix& jtj, Vector& jtr, double& cost);

/// sum (D / scale)^2 over the silhouette residuals, without lambda (for the score).
double silhouette_sum(const Vector& x, const SilhouetteTerm& term);

}  // namespace sqpose::fit
