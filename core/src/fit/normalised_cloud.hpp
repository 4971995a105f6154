// SPDX-License-Identifier: BSD-3-Clause
// The fits' normalised cloud: the finite points copied into the workspace, centred on
// their box and scaled by its largest half-extent, so that a fit does not depend on the
// cloud's units or offset; and the way back to cloud units.
#pragma once

#include <cstddef>

#include "parameters.hpp"
#include "sqpose/core/fit/superquadric_fit.hpp"

namespace sqpose::fit {

/// Copies the finite points into the workspace, normalised: (p - offset) / scale with
/// offset the box centre and scale the largest half-extent.
Status load_cloud(PointSpan cloud, FitWorkspace& ws, std::size_t& finite);

/// The fit x (normalised units) as a result in cloud units (only its superquadric set).
FitResult finish(const Vector& x, const FitWorkspace& ws);

}  // namespace sqpose::fit
