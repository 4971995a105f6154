// SPDX-License-Identifier: BSD-3-Clause
// Synthetic single-object samples: one graspable superquadric resting on a table, rendered
// by the Kinect-v1 model (kinect.hpp), segmented imperfectly as a real segmenter would, with
// the exact solid as ground truth. Every sample is a pure function of its seed.
#pragma once

#include <cstddef>
#include <cstdint>
#include <vector>

#include "sqpose/core/superquadric/superquadric.hpp"
#include "sqpose/core/types.hpp"
#include "sqpose/synth/kinect.hpp"
#include "sqpose/synth/random.hpp"

namespace sqpose::synth {

/// A segmented object cloud with its ground truth.
struct ObjectSample {
  std::vector<Vec3f> points;  ///< the segmented cloud (camera frame, metres), finite, unorganised
  Superquadric truth;         ///< the exact solid that was rendered
  Plane table;                ///< the table it rests on
  std::uint64_t seed = 0;     ///< the seed it was made from (make_object_sample(seed) redoes it)
  bool lying = false;         ///< the long axis (truth's z, a3) is horizontal; else vertical
};

/// How random samples are drawn and segmented. The defaults are the project's standard set.
struct SampleOptions {
  KinectModel camera{};
  double min_semi_axis = 0.02, max_semi_axis = 0.12;  ///< each semi-axis (m)
  double min_exponent = 0.1, max_exponent = 1.0;      ///< e1 and e2
  double min_elongation = 1.25;  ///< the longest semi-axis (a3) over the second, at least
  double lying_probability = 0.5;
  double min_distance = 0.6, max_distance = 1.5;         ///< camera to object centre (m)
  double min_elevation_deg = 30.0, max_elevation_deg = 60.0;  ///< optical axis below horizontal
  double max_camera_roll_deg = 5.0;
  double max_image_offset = 0.15;  ///< object centre offset, fraction of the half image size
  bool imperfect_segmentation = true;  ///< bleeding, attached flying pixels, missing pixels
  int bleed_radius_px = 2;             ///< table pixels this close to the silhouette ...
  double bleed_probability = 0.3;      ///< ... join the segment with this probability
  double drop_probability = 0.02;      ///< object pixels missing from the segment
  std::size_t min_points = 300;        ///< draws giving fewer points are redrawn
  std::size_t max_points = 60000;      ///< draws giving more points are redrawn
};

/// One fully specified sample: the object's shape and pose on the table and the view.
struct SampleSpec {
  Vec3d semi_axes{0.033, 0.033, 0.06};  ///< a1, a2, a3 (m)
  double e1 = 0.1, e2 = 1.0;
  int up_axis = 2;        ///< object axis along the table normal: 2 standing, 0 or 1 lying
  double yaw = 0.3;       ///< rotation about the table normal (rad)
  double distance = 0.9;  ///< camera to object centre (m)
  double elevation_deg = 45.0;  ///< the camera's optical axis, below horizontal
  double camera_roll_deg = 0.0;
  /// Where the ray to the object centre meets the image, in pixels from (cx, cy).
  double offset_u_px = 0.0, offset_v_px = 0.0;
};

/// Everything behind a sample, for tests and scene tools.
struct RenderedSample {
  SampleSpec spec;
  Scene scene;       ///< objects[0] is the sample's object
  DepthFrame frame;  ///< the rendered frame (camera = the options' camera)
  ObjectSample sample;
};

/// The random spec of a seed. Shapes, equally likely: near-box (e1, e2 both in the lowest
/// quarter of the exponent range), near-cylinder (e1 low, e2 in the highest quarter),
/// near-ellipsoid (both high) or free; a3 is the longest semi-axis; standing or lying on
/// either other axis; random yaw; the view drawn from the options' ranges.
SampleSpec draw_spec(std::uint64_t seed, const SampleOptions& options = {});

/// Places the spec's object on the table (lowest point on the plane), renders and segments.
RenderedSample render_sample(const SampleSpec& spec, std::uint64_t seed,
                             const SampleOptions& options = {});

/// A random sample; redraws (deterministically, at most 1000 times, else the last draw is
/// returned) until the point count is within [min_points, max_points].
RenderedSample make_rendered_sample(std::uint64_t seed, const SampleOptions& options = {});

/// make_rendered_sample(seed, options).sample.
ObjectSample make_object_sample(std::uint64_t seed, const SampleOptions& options = {});

/// `count` samples; sample i has seed derive_seed(seed, i) (random.hpp).
std::vector<ObjectSample> make_object_set(int count, std::uint64_t seed,
                                          const SampleOptions& options = {});

/// The seed of demo_sample().
inline constexpr std::uint64_t demo_seed = 20240607;

/// The fixed demo: a drink-can-like cylinder (r 33 mm, h 120 mm, e1 0.1, e2 1) standing on
/// the table 0.9 m from the camera, which looks down at 45 deg: render_sample(SampleSpec{},
/// demo_seed).sample. Identical on every call.
ObjectSample demo_sample();

/// Appends round(fraction * points.size()) points drawn uniformly in the cloud's bounding
/// box scaled by 1.2 about its centre. Returns the number added.
std::size_t add_uniform_outliers(ObjectSample& sample, double fraction, std::uint64_t seed);

}  // namespace sqpose::synth
