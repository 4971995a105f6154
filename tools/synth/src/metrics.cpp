// SPDX-License-Identifier: BSD-3-Clause
// Fit-accuracy metrics (metrics.hpp). volume_iou samples cell centres of a regular grid
// over the union of the two world bounding boxes, with a cheap box test before F.
#include "sqpose/synth/metrics.hpp"

#include <algorithm>
#include <cmath>
#include <cstdint>
#include <limits>
#include <numbers>
#include <vector>

namespace sqpose::eval {
namespace {

// The world-axis half extents of the solid's oriented bounding box.
Vec3d half_extent(const Superquadric& s) { return s.R.cwiseAbs() * s.a; }

int largest_axis(const Superquadric& s) {
  int k = 0;
  s.a.maxCoeff(&k);
  return k;
}

struct Tester {
  const Superquadric& s;
  Mat3d rt;
  bool inside(const Vec3d& p) const {
    const Vec3d q = rt * (p - s.t);
    if (std::abs(q.x()) > s.a.x() || std::abs(q.y()) > s.a.y() || std::abs(q.z()) > s.a.z())
      return false;
    return s.inside_outside_local(q) <= 1.0;
  }
};

}  // namespace

double centroid_error(const Superquadric& fit, const Superquadric& truth) {
  return (fit.t - truth.t).norm();
}

double principal_axis_error_deg(const Superquadric& fit, const Superquadric& truth) {
  const Vec3d u = fit.R.col(largest_axis(fit)).normalized();
  const Vec3d v = truth.R.col(largest_axis(truth)).normalized();
  const double c = std::min(1.0, std::abs(u.dot(v)));
  return std::acos(c) * 180.0 / std::numbers::pi;
}

double volume_iou(const Superquadric& a, const Superquadric& b, int grid) {
  grid = std::max(grid, 1);
  const Vec3d lo = (a.t - half_extent(a)).cwiseMin(b.t - half_extent(b));
  const Vec3d hi = (a.t + half_extent(a)).cwiseMax(b.t + half_extent(b));
  const Vec3d cell = (hi - lo) / grid;
  const Tester ta{a, a.R.transpose()}, tb{b, b.R.transpose()};
  std::int64_t both = 0, either = 0;
  for (int i = 0; i < grid; ++i) {
    for (int j = 0; j < grid; ++j) {
      for (int k = 0; k < grid; ++k) {
        const Vec3d p = lo + cell.cwiseProduct(Vec3d(i + 0.5, j + 0.5, k + 0.5));
        const bool in_a = ta.inside(p), in_b = tb.inside(p);
        both += in_a && in_b;
        either += in_a || in_b;
      }
    }
  }
  return either == 0 ? 0.0 : static_cast<double>(both) / static_cast<double>(either);
}

ObjectError evaluate(const Superquadric& fit, const Superquadric& truth, int grid) {
  return {centroid_error(fit, truth), principal_axis_error_deg(fit, truth),
          volume_iou(fit, truth, grid)};
}

double median(std::span<const double> values) {
  if (values.empty()) return std::numeric_limits<double>::quiet_NaN();
  std::vector<double> v(values.begin(), values.end());
  const std::size_t mid = v.size() / 2;
  std::nth_element(v.begin(), v.begin() + static_cast<std::ptrdiff_t>(mid), v.end());
  const double upper = v[mid];
  if (v.size() % 2 == 1) return upper;
  const double lower = *std::max_element(v.begin(), v.begin() + static_cast<std::ptrdiff_t>(mid));
  return 0.5 * (lower + upper);
}

Summary summarise(std::span<const ObjectError> errors) {
  std::vector<double> c, ax, iou;
  std::size_t good = 0;
  for (const ObjectError& e : errors) {
    c.push_back(e.centroid_m * 1000.0);
    ax.push_back(e.axis_deg);
    iou.push_back(e.iou);
    good += e.iou >= 0.5;
  }
  Summary s;
  s.median_centroid_mm = median(c);
  s.median_axis_deg = median(ax);
  s.median_iou = median(iou);
  s.frac_iou_ge_05 = errors.empty() ? std::numeric_limits<double>::quiet_NaN()
                                    : static_cast<double>(good) / static_cast<double>(errors.size());
  return s;
}

}  // namespace sqpose::eval
