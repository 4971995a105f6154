// SPDX-License-Identifier: BSD-3-Clause
// A Kinect-v1-like depth renderer of superquadrics on a table plane, deterministic for a
// seed. Sensor model: axial noise sigma = 1.425e-3 z^2 and 1/8-pixel disparity quantisation
// (Khoshelham & Elberink 2012, "Accuracy and resolution of Kinect depth data"), projector
// shadows, dropout at grazing incidence, flying pixels at depth edges.
#pragma once

#include <cstddef>
#include <cstdint>
#include <optional>
#include <vector>

#include "sqpose/core/superquadric/superquadric.hpp"
#include "sqpose/core/types.hpp"

namespace sqpose::synth {

/// The sensor: a pinhole depth camera (x right, y down, z forward; depth = z) with a
/// structured-light projector beside it.
struct KinectModel {
  int width = 640;
  int height = 480;
  double fx = 575.0, fy = 575.0;  ///< focal lengths (px)
  double cx = 319.5, cy = 239.5;  ///< principal point (px)
  double baseline = 0.075;        ///< projector offset along the camera's +x (m)
  double sigma_k = 1.425e-3;      ///< depth noise sigma = sigma_k z^2 (m); 0 = no noise
  double disparity_step = 1.0 / 8;  ///< disparity fx*baseline/z is rounded to this (px); 0 = off
  double min_depth = 0.5, max_depth = 4.0;  ///< depths outside are invalid (m)
  bool shadow = true;           ///< points the projector cannot see are invalid
  bool grazing_dropout = true;  ///< drop pixels seen at grazing incidence
  double grazing_start_deg = 75.0;  ///< dropout probability 0 at this incidence angle ...
  double grazing_full_deg = 87.0;   ///< ... rising linearly to 1 at this one
  bool flying_pixels = true;        ///< mixed depths at depth discontinuities
  double flying_jump = 0.03;        ///< 4-neighbour depth jump that makes an edge (m)
  double flying_probability = 0.5;  ///< chance that an edge pixel takes a mixed depth
};

/// A plane n.p + d = 0; n is unit and points up, towards the camera (n.0 + d > 0).
struct Plane {
  Vec3d n{0.0, -1.0, 0.0};
  double d = 0.0;
  /// Signed distance of p, positive above the plane (on the camera's side).
  double signed_distance(const Vec3d& p) const { return n.dot(p) + d; }
};

/// What is rendered: superquadric solids (camera frame, metres) and an unbounded table.
struct Scene {
  std::vector<Superquadric> objects;
  Plane table;
};

/// Why a pixel is as it is (bit flags in DepthFrame::flags).
namespace pixel_flag {
inline constexpr std::uint8_t no_hit = 1u << 0;        ///< the ray hits nothing
inline constexpr std::uint8_t shadow = 1u << 1;        ///< the projector cannot see the point
inline constexpr std::uint8_t grazing = 1u << 2;       ///< dropped at grazing incidence
inline constexpr std::uint8_t out_of_range = 1u << 3;  ///< depth outside [min, max]
inline constexpr std::uint8_t flying = 1u << 4;        ///< depth mixed across an edge (valid)
}  // namespace pixel_flag

/// Label values of DepthFrame::label.
inline constexpr std::uint16_t label_invalid = 0;
inline constexpr std::uint16_t label_table = 1;
/// The label of scene object k.
constexpr std::uint16_t object_label(std::size_t k) { return static_cast<std::uint16_t>(2 + k); }

/// A rendered frame, row-major (index v * width + u).
struct DepthFrame {
  int width = 0;
  int height = 0;
  std::vector<float> depth;           ///< metres; 0 = invalid
  std::vector<std::uint16_t> label;   ///< the surface truly seen (label_invalid iff depth is 0)
  std::vector<std::uint8_t> flags;    ///< pixel_flag bits
  /// The index of pixel (u, v) in the arrays.
  std::size_t index(int u, int v) const {
    return static_cast<std::size_t>(v) * static_cast<std::size_t>(width) +
           static_cast<std::size_t>(u);
  }
};

/// Renders the scene from the camera at the origin. Deterministic for a seed; each random
/// effect draws from its own per-pixel stream, so switching one effect off leaves the
/// others' random numbers unchanged. Objects need a > 0, e1, e2 > 0; convex ones (e1, e2
/// <= 2) are ray-cast exactly, others by fixed-step marching (see intersect).
DepthFrame render(const Scene& scene, const KinectModel& camera, std::uint64_t seed);

/// The organised point cloud of a frame (camera frame, metres), NaN for invalid pixels.
std::vector<Vec3f> back_project(const DepthFrame& frame, const KinectModel& camera);

/// The camera-frame point of pixel (u, v) at depth z.
Vec3d pixel_point(const KinectModel& camera, double u, double v, double z);

/// The first intersection of the ray o + s dir (dir unit) with the solid, for s in
/// [s_min, s_max]: the first s with F <= 1, to ~1e-7 m. Exact for convex solids (e1, e2 <=
/// 2); non-convex ones are marched in steps of min(a)/64, missing thinner chords.
std::optional<double> intersect(const Superquadric& sq, const Vec3d& o, const Vec3d& dir,
                                double s_min, double s_max);

/// The outward unit surface normal (the gradient of F) at p, in the camera frame.
Vec3d surface_normal(const Superquadric& sq, const Vec3d& p);

/// The support distance of the solid in unit direction u: max over the solid of u.(p - t),
/// e.g. how far the lowest point lies below the centre. Exact (the dual norm) for e1, e2
/// < 2; from a dense surface sampling otherwise.
double support_distance(const Superquadric& sq, const Vec3d& u);

}  // namespace sqpose::synth
