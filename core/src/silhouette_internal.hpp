// SPDX-License-Identifier: BSD-3-Clause
// Internal entry points of silhouette.cpp for its own tests: not installed, not API.
#pragma once

#include <cstdint>

#include "sqpose/core/fit/silhouette.hpp"

namespace sqpose::internal {

/// SilhouetteField's distance transform: dist (kSide x kSide, row-major) gets each cell's
/// (1, sqrt 2) chamfer distance in cells to the nearest cell with mask != 0 (0 there;
/// 1e6, unreached, when the mask is empty). The two raster passes of the textbook scan,
/// with each row's in-row terms by doubling (silhouette.cpp): the same minima, within an
/// ulp or so of the scan's rounding.
void chamfer_field(const std::uint8_t* mask, float* dist);

/// SilhouetteField's nearest depths over a window: field (kSide x kSide, row-major) gets
/// each cell's least value over the (2r + 1)^2 cells around it that lie in the grid (r
/// clamped to [0, kSide]); `scratch` (kSide x kSide) is overwritten.
void window_min_field(float* field, float* scratch, int r);

}  // namespace sqpose::internal
