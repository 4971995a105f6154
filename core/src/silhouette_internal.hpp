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

}  // namespace sqpose::internal
