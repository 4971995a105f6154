// SPDX-License-Identifier: BSD-3-Clause
#include "json.hpp"

#include <cstdio>

namespace sqpose::cli {
namespace {

std::string num(double v) {
  char buf[32];
  std::snprintf(buf, sizeof buf, "%.9g", v);
  return buf;
}

std::string vec3(const Vec3d& v) { return "[" + num(v.x()) + "," + num(v.y()) + "," + num(v.z()) + "]"; }

std::string shape_and_pose(const Superquadric& s) {
  std::string rot = "[";
  for (int r = 0; r < 3; ++r) {
    rot += (r ? ",[" : "[") + num(s.R(r, 0)) + "," + num(s.R(r, 1)) + "," + num(s.R(r, 2)) + "]";
  }
  rot += "]";
  return "\"shape\":{\"a\":" + vec3(s.a) + ",\"epsilon\":[" + num(s.e1) + "," + num(s.e2) +
         "]},\"pose\":{\"position\":" + vec3(s.t) + ",\"rotation\":" + rot + "}";
}

}  // namespace

std::string superquadric_json(const Superquadric& sq) { return "{" + shape_and_pose(sq) + "}"; }

std::string fit_json(const FitResult& r, const char* method, double time_ms) {
  return "{" + shape_and_pose(r.superquadric) + ",\"fit\":{\"method\":\"" + method +
         "\",\"error\":" + num(r.error) + ",\"points_in\":" + std::to_string(r.points_in) +
         ",\"points_finite\":" + std::to_string(r.points_finite) +
         ",\"points_used\":" + std::to_string(r.points_used) +
         ",\"scales_used\":" + std::to_string(r.scales_used) +
         ",\"iterations\":" + std::to_string(r.iterations) + ",\"termination\":\"" +
         lm::to_string(r.termination) + "\"},\"time_ms\":" + num(time_ms) + "}";
}


}  // namespace sqpose::cli
