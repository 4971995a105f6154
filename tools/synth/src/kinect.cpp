// SPDX-License-Identifier: BSD-3-Clause
// The Kinect-v1-like renderer: analytic table plane, superquadrics by safe Newton steps on
// the convex gauge function along each ray, projector shadows, grazing dropout,
// flying pixels, axial noise sigma_k z^2 and disparity quantisation (Khoshelham & Elberink
// 2012). Each random effect has its own counter-based stream indexed by pixel, so a pixel's
// draws do not depend on the other pixels or on which effects are switched on.
#include "sqpose/synth/kinect.hpp"

#include <algorithm>
#include <cmath>
#include <limits>
#include <numbers>

#include "sqpose/synth/random.hpp"

namespace sqpose::synth {
namespace {

constexpr double kHitTolerance = 1e-7;  // precision of a hit along the ray (m)
constexpr double kInf = std::numeric_limits<double>::infinity();

// One solid prepared for ray casting. In the scaled local frame q' = q / a the solid is
// {N(q') <= 1} with N = F^(e1/2), a nested l_(2/e2), l_(2/e1) norm when e1, e2 <= 2. Along
// a ray phi(s) = N(q'(s)) is then convex, so a Newton step on phi(s) = 1 from the near side
// never passes the first root, and phi' >= 0 while phi > 1 proves a miss. N is Lipschitz
// (N <= |q'| for e <= 1, <= sqrt(3)|q'| for e <= 2), which gives a second safe step for
// where the derivative is unusable. Non-convex solids (e > 2) are marched in fixed steps.
struct Solid {
  Mat3d rt;  // R^T
  Vec3d t, a, box;
  double p2, r21, p1, half_e1;
  double safe_scale, min_step, radius2;
  bool convex;

  explicit Solid(const Superquadric& sq)
      : rt(sq.R.transpose()),
        t(sq.t),
        a(sq.a),
        box(sq.a * (1.0 + 1e-9)),
        p2(2.0 / sq.e2),
        r21(sq.e2 / sq.e1),
        p1(2.0 / sq.e1),
        half_e1(sq.e1 / 2.0),
        safe_scale(sq.a.minCoeff() / (std::max(sq.e1, sq.e2) <= 1.0 ? 1.0 : std::numbers::sqrt3)),
        min_step(sq.a.minCoeff() / 64.0),
        radius2(sq.a.squaredNorm() * (1.0 + 1e-6)),
        convex(std::max(sq.e1, sq.e2) <= 2.0) {}

  // F at the local point q and its local gradient.
  double inside_outside(const Vec3d& q, Vec3d& grad) const {
    const double x = std::abs(q.x()) / a.x(), y = std::abs(q.y()) / a.y(),
                 z = std::abs(q.z()) / a.z();
    const double px = std::pow(x, p2), py = std::pow(y, p2), pz = std::pow(z, p1);
    const double xy = px + py;
    const double m = xy > 0.0 ? std::pow(xy, r21) : 0.0;
    // dF/dx = (2/e1) (X+Y)^(e2/e1 - 1) X / x' / a1 sign(x), likewise y; dF/dz likewise.
    const double mxy = xy > 0.0 ? m / xy : 0.0;
    grad.x() = x > 0.0 ? std::copysign(p1 * mxy * (px / x) / a.x(), q.x()) : 0.0;
    grad.y() = y > 0.0 ? std::copysign(p1 * mxy * (py / y) / a.y(), q.y()) : 0.0;
    grad.z() = z > 0.0 ? std::copysign(p1 * (pz / z) / a.z(), q.z()) : 0.0;
    return m + pz;
  }

  // phi = N(q / a) at the local point q and its derivative along the local direction d.
  void evaluate(const Vec3d& q, const Vec3d& d, double& phi, double& slope) const {
    Vec3d grad;
    const double f = inside_outside(q, grad);
    phi = std::pow(f, half_e1);
    slope = f > 0.0 ? half_e1 * phi / f * grad.dot(d) : 0.0;
  }

  // The outward unit normal at the world point p.
  Vec3d normal(const Vec3d& p) const {
    Vec3d grad;
    inside_outside(rt * (p - t), grad);
    const double m = grad.cwiseAbs().maxCoeff();
    if (!(m > 0.0) || !std::isfinite(m)) return (p - t).normalized();  // degenerate spot
    return (rt.transpose() * (grad / m)).normalized();
  }

  // Clips the local ray o + s d to the (slightly enlarged) bounding box.
  bool clip(const Vec3d& o, const Vec3d& d, double& s0, double& s1) const {
    for (int i = 0; i < 3; ++i) {
      if (std::abs(d[i]) < 1e-300) {
        if (std::abs(o[i]) > box[i]) return false;
        continue;
      }
      const double inv = 1.0 / d[i];
      double ta = (-box[i] - o[i]) * inv, tb = (box[i] - o[i]) * inv;
      if (ta > tb) std::swap(ta, tb);
      s0 = std::max(s0, ta);
      s1 = std::min(s1, tb);
      if (s0 > s1) return false;
    }
    return true;
  }

  // First s in [s_min, s_max] with the local point inside; d is unit.
  std::optional<double> first_hit_local(const Vec3d& o, const Vec3d& d, double s_min,
                                        double s_max) const {
    double s0 = s_min, s1 = s_max;
    if (!clip(o, d, s0, s1)) return std::nullopt;
    if (!convex) return march(o, d, s0, s1);
    double s = s0;
    for (int it = 0; it < 200; ++it) {
      double phi = 0.0, slope = 0.0;
      evaluate(o + s * d, d, phi, slope);
      if (phi <= 1.0) return s;
      double step = (phi - 1.0) * safe_scale;
      if (std::isfinite(slope)) {
        if (slope >= 0.0) return std::nullopt;  // past the minimum of phi, still outside
        step = std::max(step, (phi - 1.0) / -slope);
      }
      if (step < kHitTolerance) return s + step;  // converged onto the surface
      s += step;
      if (s > s1) return std::nullopt;
    }
    return std::nullopt;
  }

  // Fixed steps of min(a)/64 with a sign test, then bisection (non-convex solids).
  std::optional<double> march(const Vec3d& o, const Vec3d& d, double s0, double s1) const {
    auto inside = [&](double s) {
      double phi = 0.0, slope = 0.0;
      evaluate(o + s * d, d, phi, slope);
      return phi <= 1.0;
    };
    if (inside(s0)) return s0;
    for (double s = s0; s < s1;) {
      const double sn = std::min(s + min_step, s1);
      if (inside(sn)) {
        double lo = s, hi = sn;
        for (int k = 0; k < 64 && hi - lo > kHitTolerance; ++k) {
          const double mid = 0.5 * (lo + hi);
          (inside(mid) ? hi : lo) = mid;
        }
        return hi;
      }
      s = sn;
    }
    return std::nullopt;
  }

  std::optional<double> first_hit(const Vec3d& o, const Vec3d& d, double s_min,
                                  double s_max) const {
    // Cheap rejection: the segment misses the bounding sphere.
    const Vec3d w = t - o;
    const double along = std::clamp(w.dot(d), s_min, s_max);
    if ((w - along * d).squaredNorm() > radius2) return std::nullopt;
    return first_hit_local(rt * (o - t), rt * d, s_min, s_max);
  }
};

// Pixel rays with z = 1: the ray parameter along them is the depth.
Vec3d pixel_ray(const KinectModel& cam, int u, int v) {
  return {(u - cam.cx) / cam.fx, (v - cam.cy) / cam.fy, 1.0};
}

struct PixelBox {
  int u0, u1, v0, v1;  // inclusive
};

// The image box that contains the projection of the solid's bounding box.
PixelBox projected_box(const Superquadric& sq, const KinectModel& cam) {
  const PixelBox full{0, cam.width - 1, 0, cam.height - 1};
  double u_lo = kInf, u_hi = -kInf, v_lo = kInf, v_hi = -kInf;
  for (int c = 0; c < 8; ++c) {
    const Vec3d q((c & 1 ? 1 : -1) * sq.a.x(), (c & 2 ? 1 : -1) * sq.a.y(),
                  (c & 4 ? 1 : -1) * sq.a.z());
    const Vec3d p = sq.to_world(q);
    if (p.z() < 1e-3) return full;  // straddles the camera plane
    const double u = cam.fx * p.x() / p.z() + cam.cx, v = cam.fy * p.y() / p.z() + cam.cy;
    u_lo = std::min(u_lo, u);
    u_hi = std::max(u_hi, u);
    v_lo = std::min(v_lo, v);
    v_hi = std::max(v_hi, v);
  }
  auto clamp_i = [](double x, int hi) {
    return static_cast<int>(std::clamp(x, -1.0, static_cast<double>(hi + 1)));
  };
  return {std::max(0, clamp_i(std::floor(u_lo) - 1, cam.width)),
          std::min(cam.width - 1, clamp_i(std::ceil(u_hi) + 1, cam.width)),
          std::max(0, clamp_i(std::floor(v_lo) - 1, cam.height)),
          std::min(cam.height - 1, clamp_i(std::ceil(v_hi) + 1, cam.height))};
}

}  // namespace

Vec3d pixel_point(const KinectModel& camera, double u, double v, double z) {
  return {z * (u - camera.cx) / camera.fx, z * (v - camera.cy) / camera.fy, z};
}

std::optional<double> intersect(const Superquadric& sq, const Vec3d& o, const Vec3d& dir,
                                double s_min, double s_max) {
  return Solid(sq).first_hit(o, dir, s_min, s_max);
}

Vec3d surface_normal(const Superquadric& sq, const Vec3d& p) { return Solid(sq).normal(p); }

double support_distance(const Superquadric& sq, const Vec3d& u) {
  const Vec3d ul = sq.R.transpose() * u;
  if (sq.e1 < 2.0 && sq.e2 < 2.0) {
    // The support function of {N(q / a) <= 1} is the dual norm N*(a o u): nested
    // l_(2/(2-e2)), l_(2/(2-e1)) norms.
    Vec3d w = sq.a.cwiseProduct(ul).cwiseAbs();
    const double scale = w.maxCoeff();
    if (!(scale > 0.0)) return 0.0;
    w /= scale;
    const double q2 = 2.0 / (2.0 - sq.e2), q1 = 2.0 / (2.0 - sq.e1);
    const double m = std::pow(std::pow(w.x(), q2) + std::pow(w.y(), q2), 1.0 / q2);
    return scale * std::pow(std::pow(m, q1) + std::pow(w.z(), q1), 1.0 / q1);
  }
  double best = 0.0;  // non-convex shapes: dense sampling of the surface
  constexpr int n_eta = 513, n_omega = 1024;
  for (int i = 0; i < n_eta; ++i) {
    const double eta = -std::numbers::pi / 2 + std::numbers::pi * i / (n_eta - 1);
    for (int j = 0; j < n_omega; ++j) {
      const double omega = -std::numbers::pi + 2.0 * std::numbers::pi * j / n_omega;
      best = std::max(best, u.dot(sq.surface_point(eta, omega) - sq.t));
    }
  }
  return best;
}

namespace {

// 1. Visibility from the camera: the distance along each pixel's unit ray to the nearest
// surface (kInf where none) and that surface's label. Returns each object's image box.
std::vector<PixelBox> cast_visibility(const Scene& scene, const std::vector<Solid>& solids,
                                      const KinectModel& cam, DepthFrame& f,
                                      std::vector<double>& dist) {
  const int w = cam.width, h = cam.height;
  const Plane& table = scene.table;
  for (int v = 0; v < h; ++v) {
    for (int u = 0; u < w; ++u) {
      const Vec3d dir = pixel_ray(cam, u, v).normalized();
      const double den = table.n.dot(dir);
      if (den < 0.0) {
        const double s = -table.d / den;
        if (s > 0.0) {
          dist[f.index(u, v)] = s;
          f.label[f.index(u, v)] = label_table;
        }
      }
    }
  }
  std::vector<PixelBox> boxes;
  for (std::size_t k = 0; k < solids.size(); ++k) {
    boxes.push_back(projected_box(scene.objects[k], cam));
    const PixelBox& box = boxes.back();
    const Vec3d o_local = solids[k].rt * (-solids[k].t);
    for (int v = box.v0; v <= box.v1; ++v) {
      for (int u = box.u0; u <= box.u1; ++u) {
        const std::size_t i = f.index(u, v);
        const Vec3d dir = pixel_ray(cam, u, v).normalized();
        if (auto s = solids[k].first_hit_local(o_local, solids[k].rt * dir, 0.0, dist[i])) {
          dist[i] = *s;
          f.label[i] = object_label(k);
        }
      }
    }
  }
  return boxes;
}

// Whether the projector lights the point p of pixel (u, v), on the surface with outward
// normal `normal` of solid `self` (solids.size() for the table).
bool lit_by_projector(const std::vector<Solid>& solids, const std::vector<PixelBox>& boxes,
                      const KinectModel& cam, const Vec3d& p, const Vec3d& normal,
                      std::size_t self, int u, int v) {
  const Vec3d projector(cam.baseline, 0.0, 0.0);
  const Vec3d to = projector - p;
  const double len = to.norm();
  // A convex solid shades itself exactly where it faces away from the projector.
  bool lit = normal.dot(to) > 0.0;
  for (std::size_t k = 0; lit && k < solids.size(); ++k) {
    if (k == self && solids[k].convex) continue;
    // The segment to the projector images onto row v, from u towards the
    // projector's side, so only objects whose box reaches there can shade.
    if (v < boxes[k].v0 || v > boxes[k].v1) continue;
    if (cam.baseline >= 0.0 ? u > boxes[k].u1 : u < boxes[k].u0) continue;
    const double start = k == self ? 1e-5 : 0.0;
    lit = !solids[k].first_hit(p, to / len, start, len).has_value();
  }
  return lit;
}

// Whether pixel i, seen along `ray` on a surface with normal `normal`, drops out for
// grazing incidence (its own random draw).
bool grazing_dropout(const KinectModel& cam, const Vec3d& ray, const Vec3d& normal,
                     std::uint64_t key_drop, std::size_t i) {
  const double cos_start = std::cos(cam.grazing_start_deg * std::numbers::pi / 180.0);
  const double c = std::abs(normal.dot(ray)) / ray.norm();
  if (c >= cos_start) return false;
  const double angle = std::acos(std::min(1.0, c)) * 180.0 / std::numbers::pi;
  const double prob = (angle - cam.grazing_start_deg) /
                      (cam.grazing_full_deg - cam.grazing_start_deg);
  return hashed_uniform(key_drop, i) < prob;
}

// 2. Projector shadow and grazing dropout, on the noise-free depth: `dist` (distances
// along the unit rays) becomes the clean depth (0 = invalid).
void shade_and_drop(const Scene& scene, const std::vector<Solid>& solids,
                    const std::vector<PixelBox>& boxes, const KinectModel& cam,
                    std::uint64_t key_drop, DepthFrame& f, std::vector<double>& dist) {
  for (int v = 0; v < cam.height; ++v) {
    for (int u = 0; u < cam.width; ++u) {
      const std::size_t i = f.index(u, v);
      const double s = dist[i];
      dist[i] = 0.0;
      if (f.label[i] == label_invalid) {
        f.flags[i] |= pixel_flag::no_hit;
        continue;
      }
      const Vec3d ray = pixel_ray(cam, u, v);
      const double depth = s / ray.norm();
      if (depth < 0.9 * cam.min_depth || depth > 1.1 * cam.max_depth) {  // noise cannot save it
        f.flags[i] |= pixel_flag::out_of_range;
        f.label[i] = label_invalid;
        continue;
      }
      const Vec3d p = depth * ray;
      const bool on_table = f.label[i] == label_table;
      const std::size_t self = on_table ? solids.size() : f.label[i] - 2u;
      const Vec3d normal = on_table ? scene.table.n : solids[self].normal(p);
      bool dropped = false;
      if (cam.shadow && !lit_by_projector(solids, boxes, cam, p, normal, self, u, v)) {
        f.flags[i] |= pixel_flag::shadow;
        dropped = true;
      }
      if (!dropped && cam.grazing_dropout && grazing_dropout(cam, ray, normal, key_drop, i)) {
        f.flags[i] |= pixel_flag::grazing;
        dropped = true;
      }
      if (dropped) {
        f.label[i] = label_invalid;
        continue;
      }
      dist[i] = depth;
    }
  }
}

// 3. Flying pixels: an edge pixel takes a depth between its own and its neighbour's; the
// others take their clean depth z.
void fly_edges(const std::vector<double>& z, const KinectModel& cam, std::uint64_t key_fly,
               DepthFrame& f) {
  const int w = cam.width, h = cam.height;
  for (int v = 0; v < h; ++v) {
    for (int u = 0; u < w; ++u) {
      const std::size_t i = f.index(u, v);
      if (z[i] == 0.0) continue;
      double jump = 0.0;
      auto consider = [&](std::size_t j) {
        if (z[j] != 0.0 && std::abs(z[j] - z[i]) > std::abs(jump)) jump = z[j] - z[i];
      };
      if (cam.flying_pixels) {
        if (u > 0) consider(i - 1);
        if (u + 1 < w) consider(i + 1);
        if (v > 0) consider(i - static_cast<std::size_t>(w));
        if (v + 1 < h) consider(i + static_cast<std::size_t>(w));
      }
      if (std::abs(jump) > cam.flying_jump &&
          hashed_uniform(key_fly, 2 * i) < cam.flying_probability) {
        const double weight = 0.1 + 0.8 * hashed_uniform(key_fly, 2 * i + 1);
        f.depth[i] = static_cast<float>(z[i] + weight * jump);
        f.flags[i] |= pixel_flag::flying;
      } else {
        f.depth[i] = static_cast<float>(z[i]);
      }
    }
  }
}

// 4. Axial noise, then disparity quantisation, then the working range.
void add_noise(const KinectModel& cam, std::uint64_t key_noise, DepthFrame& f) {
  const std::size_t n = f.depth.size();
  const double fb = cam.fx * std::abs(cam.baseline);
  const double fb_steps = cam.disparity_step > 0.0 ? fb / cam.disparity_step : 0.0;
  auto finish = [&](std::size_t i, double gauss) {
    const double z0 = f.depth[i];
    double zn = z0 + cam.sigma_k * z0 * z0 * gauss;
    if (fb_steps > 0.0 && zn > 0.0) {
      const double steps = std::floor(fb_steps / zn + 0.5);  // disparity in steps
      zn = steps > 0.0 ? fb_steps / steps : 0.0;
    }
    if (!(zn >= cam.min_depth && zn <= cam.max_depth)) {
      f.flags[i] |= pixel_flag::out_of_range;
      f.label[i] = label_invalid;
      f.depth[i] = 0.0f;
      return;
    }
    f.depth[i] = static_cast<float>(zn);
  };
  for (std::size_t j = 0; 2 * j < n; ++j) {  // pixels 2j and 2j + 1 share a Box–Muller pair
    const std::size_t i0 = 2 * j, i1 = 2 * j + 1;
    const bool v0 = f.depth[i0] != 0.0f, v1 = i1 < n && f.depth[i1] != 0.0f;
    if (!v0 && !v1) continue;
    double g0 = 0.0, g1 = 0.0;
    hashed_normal_pair(key_noise, j, g0, g1);
    if (v0) finish(i0, g0);
    if (v1) finish(i1, g1);
  }
}

}  // namespace

DepthFrame render(const Scene& scene, const KinectModel& cam, std::uint64_t seed) {
  const std::size_t n = static_cast<std::size_t>(cam.width) * static_cast<std::size_t>(cam.height);
  DepthFrame f;
  f.width = cam.width;
  f.height = cam.height;
  f.depth.assign(n, 0.0f);
  f.label.assign(n, label_invalid);
  f.flags.assign(n, 0);

  std::vector<Solid> solids;
  solids.reserve(scene.objects.size());
  for (const Superquadric& sq : scene.objects) solids.emplace_back(sq);

  std::vector<double> dist(n, kInf);
  const std::vector<PixelBox> boxes = cast_visibility(scene, solids, cam, f, dist);
  shade_and_drop(scene, solids, boxes, cam, derive_seed(seed, 1), f, dist);
  fly_edges(dist, cam, derive_seed(seed, 2), f);
  add_noise(cam, derive_seed(seed, 3), f);
  return f;
}

std::vector<Vec3f> back_project(const DepthFrame& frame, const KinectModel& camera) {
  const float nan = std::numeric_limits<float>::quiet_NaN();
  std::vector<Vec3f> cloud(frame.depth.size(), Vec3f(nan, nan, nan));
  for (int v = 0; v < frame.height; ++v) {
    for (int u = 0; u < frame.width; ++u) {
      const std::size_t i = frame.index(u, v);
      if (frame.depth[i] > 0.0f) cloud[i] = pixel_point(camera, u, v, frame.depth[i]).cast<float>();
    }
  }
  return cloud;
}

}  // namespace sqpose::synth
