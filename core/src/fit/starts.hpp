// SPDX-License-Identifier: BSD-3-Clause
// The starts of the fits: the PCA of the normalised cloud (or of an even subsample), each
// principal axis as the superquadric's z in turn, and each start's box of bounds.
#pragma once

#include <cstddef>

#include "parameters.hpp"
#include "sqpose/core/fit/pca.hpp"
#include "sqpose/core/fit/superquadric_fit.hpp"
#include "sqpose/core/status.hpp"
#include "sqpose/core/voxel/voxel_grid.hpp"

namespace sqpose::fit {

/// Bounds and the PCA starts (each principal axis as z in turn) in normalised units.
struct Start {
  std::size_t set_aside = 0;  ///< sample points the density filter set aside
  Pca pca;
  double max_extent = 0.0;  ///< robust largest extent (normalised units)
  Vector starts[3];
  Vector lower[3], upper[3];  ///< each start's box (sizes bounded along its own axes)
};

/// The density filter of the start (MultiscaleOptions::density_filter), in normalised units.
struct StartFilter {
  double ratio = 0.0;
  float leaf = 0.0f;
  Vec3f origin = Vec3f::Zero();
  VoxelGrid::Box box{};  ///< bounds every point
};

/// Errc::invalid_argument unless 0 < e_min <= e_max, size_min_fraction > 0 and
/// size_margin_fraction >= 0.
Status validate(const FitBounds& b);

/// The three starts and their bounds (`b`, valid) of the normalised cloud in ws, from the
/// sample without its sparse points when `filter` is given (its points set aside counted).
/// \return the PCA's errors.
Result<Start> make_starts(FitWorkspace& ws, const FitBounds& b, const StartFilter* filter);

}  // namespace sqpose::fit
