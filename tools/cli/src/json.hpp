// SPDX-License-Identifier: BSD-3-Clause
// The JSON the CLI prints: one object per command, numbers with enough digits to
// round-trip a float, never NaN (callers check finiteness first).
#pragma once

#include <string>

#include "sqpose/core/fit/superquadric_fit.hpp"

namespace sqpose::cli {

/// `{"shape":{...},"pose":{...},"fit":{...},"time_ms":T}` for one fit (see README).
std::string fit_json(const FitResult& r, const char* method, double time_ms);
/// `{"a":[..],"epsilon":[..],"position":[..],"rotation":[[..],..]}` of a superquadric.
std::string superquadric_json(const Superquadric& sq);

}  // namespace sqpose::cli
