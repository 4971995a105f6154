// SPDX-License-Identifier: BSD-3-Clause
// One depth frame -> the table plane -> the objects standing on it -> a superquadric per
// object. The stages, each usable alone (the benchmark times them one by one):
//
//   depth_to_points     a 16-bit (mm, TUM x5000, raw Kinect 11-bit disparity) or float
//                       depth image and pinhole intrinsics -> an organised cloud (the pixel
//                       grid is kept; invalid pixels are NaN)
//   find_table_plane    RANSAC (deterministic, adaptive stop) on a regular lattice of the
//                       valid pixels, restricted to planes whose normal is within
//                       max_tilt_deg of an "up" hint and faces the camera, then two
//                       least-squares refinements on the inliers (Fischler & Bolles 1981;
//                       the tabletop recipe of Rusu et al., "Close-range scene segmentation
//                       and reconstruction of 3D point cloud maps for mobile manipulation in
//                       domestic environments", IROS 2009)
//   segment_objects     pixels above the plane, connected on the organised grid (4-
//                       neighbours, no depth discontinuity, no concave crease between them)
//                       into clusters, grown a few pixels into a lower height band
//                       (hysteresis: an object keeps most of its lowest centimetre); the
//                       graspable ones (size limits, centre over the plane's inliers)
//                       become objects
//   fit_objects         fit_multiscale on each object's points, except the clusters that
//                       lie inside the solid of a larger one fitted before them: those
//                       join it as parts (fit_scene_object); no solid passes below the
//                       plane
//
// Everything runs over a SceneWorkspace created once (about 20 MB at the default
// capacities: static storage or one allocation at start-up); after that nothing is
// allocated (proven by tests/core/scene/scene_alloc_test.cpp). Errors are values; a frame
// in which nothing can be found is a valid result with a reason, not an error.
#pragma once

#include <cstddef>
#include <cstdint>
#include <span>

#include "sqpose/core/capacity.hpp"
#include "sqpose/core/fit/superquadric_fit.hpp"
#include "sqpose/core/fixed_vector.hpp"
#include "sqpose/core/status.hpp"
#include "sqpose/core/types.hpp"

namespace sqpose::scene {

/// Pinhole intrinsics of the depth camera: pixel (u, v) at depth z is the point
/// (z (u - cx) / fx, z (v - cy) / fy, z) (x right, y down, z forward, metres).
struct Intrinsics {
  double fx = 525.0, fy = 525.0;  ///< focal lengths (px)
  double cx = 319.5, cy = 239.5;  ///< principal point (px)
};

/// Ok, or Errc::invalid_argument ("absurd intrinsics") unless fx, fy are finite and in
/// [10, 100000] px and cx, cy finite and within one image size of the image.
Status validate(const Intrinsics& k, int width, int height);

/// How the 16-bit samples of a depth image encode depth.
enum class DepthEncoding : std::uint8_t {
  linear,            ///< z = sample * metres_per_count; 0 = no reading
  kinect_disparity,  ///< raw Kinect v1 11-bit disparity d: z = 0.1236 tan(d / 2842.5 + 1.1863) m (core/sensor/kinect_depth.hpp); 2047 none
                     ///< (the NYU toolbox / Open3D conversion); 2047 = no reading
};

/// A view of a row-major 16-bit depth image (not owned).
struct DepthImage {
  std::span<const std::uint16_t> samples;
  int width = 0;
  int height = 0;
  DepthEncoding encoding = DepthEncoding::linear;
  double metres_per_count = 0.001;  ///< linear only: 0.001 for mm, 0.0002 for TUM (x5000)
};

/// A view of an organised cloud: row-major, index v * width + u, NaN = invalid.
struct OrganisedCloud {
  PointSpan points;
  int width = 0;
  int height = 0;
};

/// The table plane n.p + d = 0, n unit and towards the camera (d > 0: the camera is on
/// its positive side, so signed_distance > 0 means "above the plane").
struct ScenePlane {
  Vec3d n{0.0, -1.0, 0.0};
  double d = 0.0;
  std::size_t inliers = 0;  ///< pixels of the frame within the inlier band
  double signed_distance(const Vec3d& p) const { return n.dot(p) + d; }
};

struct SceneOptions {
  // Depth validity.
  double min_depth = 0.3;  ///< readings nearer than this are invalid (m)
  double max_depth = 8.0;  ///< readings farther than this are invalid (m)

  // Table plane. Distance bands grow as a + b z^2, like Kinect depth noise and
  // disparity quantisation (Khoshelham & Elberink 2012).
  Vec3d up_hint{0.0, -1.0, 0.0};  ///< "up" in the camera frame (camera y points down)
  double max_tilt_deg = 75.0;     ///< the plane normal is within this angle of up_hint
  double plane_band_a = 0.006;    ///< inlier if |distance| < a + b z^2 (m)
  double plane_band_b = 0.006;    ///< (m^-1)
  int ransac_iterations = 300;    ///< hypotheses at most (the adaptive stop ends earlier)
  double ransac_confidence = 0.999;
  std::uint64_t seed = 0x5eedu;   ///< of RANSAC's deterministic sampler
  double min_plane_fraction = 0.05;  ///< the plane holds at least this of the valid pixels
  std::size_t min_plane_inliers = 500;
  /// A table is opaque: the camera sees nothing beyond it through its own extent. When
  /// more lattice samples lie below the plane (beyond its band) with their rays crossing
  /// it inside the inliers' convex hull than this fraction of its inlier samples, the
  /// plane is no table: a plane cutting through a steeper surface (a ramp, a box face
  /// and the wall behind it) has as much of that surface beyond it as on it. 1: no test.
  double max_see_through = 0.1;

  // Object clusters.
  double object_height_a = 0.004;  ///< an object pixel lies more than a + b z^2 above ...
  double object_height_b = 0.003;  ///< ... the plane (m, m^-1)
  double max_height = 0.6;         ///< ... and less than this (m)
  /// Hysteresis below the object band: a pixel lower than it but more than
  /// grow_height_a + grow_height_b z^2 above the plane joins a cluster it touches (no depth
  /// step between them), at most grow_steps pixels away from the cluster's pixels above
  /// the object band; it never starts one. This keeps most of an object's lowest
  /// centimetre (the band is there for the table's noise) without letting a cluster
  /// spread over the table. grow_steps = 0 turns it off.
  double grow_height_a = 0.002;
  double grow_height_b = 0.002;
  int grow_steps = 4;
  double jump_a = 0.01;            ///< neighbours join if |z_i - z_j| < a + b z^2 (m)
  double jump_b = 0.01;
  /// Split at concave creases (a box standing on a box, a can beside a box): a pixel
  /// whose point lies behind the chord of its neighbours `crease_step` pixels away (in u
  /// or v) by more than crease_a + crease_b z^2 starts no connection. 0 turns it off.
  /// (The defaults were chosen on the OSD scenes: docs/scene.md.)
  int crease_step = 8;
  double crease_a = 0.0025;
  double crease_b = 0.0025;
  /// The pixels of rejected clusters (specks of fewer than min_cluster_points: mostly an
  /// object's flying pixels, which the depth-step rule cuts off) and the object-band
  /// pixels no cluster reached (on concave creases) within this many pixels of a kept
  /// cluster, and at its depth (its box's as it grows, 1 cm margin), join it, a ring of
  /// pixels at a time. 0: none do. (They are mostly the object's own pixels: its fit is
  /// more accurate with them, docs/scene.md.)
  int absorb_specks = 5;
  std::size_t min_cluster_points = 150;
  std::size_t max_cluster_points = capacity::kMaxClusterPoints;
  double max_object_extent = 0.5;  ///< the largest box side of a graspable object (m)
  bool require_support = true;     ///< the object's centre projects inside the plane's inliers

  /// The fit of each object: the view fit's three starts (its density filter costs more
  /// time than the frame has), a candidate dropped on a scale where its score exceeds 1.1
  /// times the best (the view fit's 1.2 keeps near-ties to the end; 1.1 is as accurate
  /// for fewer fit instructions). Without frame_hull use one start: the start score alone
  /// can prefer a solid that balloons into the hidden side. Solina's residual, not the
  /// view fit's sized radial one, which is less accurate on the scenes. The short start
  /// solves on voxels 1.5 times the first scale's, and three scales, not four: as
  /// accurate, a better worst tenth and fewer fit instructions. (The figures:
  /// docs/scene.md.)
  MultiscaleOptions fit{.scales = 3, .start_leaf_factor = 1.5, .keep_starts = 3, .prune_ratio = 1.1};
  /// Objects whose lowest point is within support_contact of the plane are fitted with
  /// the support-plane prior (MultiscaleOptions::support); stacked ones are not. Off by
  /// default: the scenes' fits are less accurate with it (docs/scene.md).
  bool use_support_prior = false;
  double support_contact = 0.02;
  /// No fitted solid passes below the table plane: one that does is lifted along the
  /// plane's normal until it rests on it (fit_multiscale does the same under the prior).
  /// Without it many fits pass below the table, some by centimetres (docs/scene.md).
  bool never_below_plane = true;
  /// ...and an object standing on it rests on it, its top where the fit put it: the
  /// solid fitted to an object whose lowest point is within support_contact of the plane,
  /// floating above it by less than rest_max_gap or reaching through it, with an axis
  /// within rest_max_tilt_deg of its normal, is stretched down or shrunk up onto the
  /// plane (rest_on; before the lift, which takes what it leaves). 0: off. The standing
  /// objects' centroids and fitted tops are much nearer the truth than lifted only
  /// (docs/scene.md). The tilt limit is off by default: a solid's most upright axis is
  /// always within 54.7 deg of the normal, and 60 (every solid) measured better than 20,
  /// though for a tilted axis the top is kept only approximately.
  double rest_max_gap = 0.05;
  double rest_max_tilt_deg = 60.0;
  /// The objects are fitted with the one-view visual hull of the frame: the hull
  /// (MultiscaleOptions::silhouette) counts as unseen the pixels around the object where
  /// something else stood in front of it or the view cannot tell — another object's pixels
  /// nearer than the object's farthest point, or any other reading not behind it
  /// (occluded_directions) — so a neighbour that hides part of it does not cut the solid. Off, and for clusters under
  /// frame_hull_min_points: `fit` with one start and no hull.
  bool frame_hull = true;
  /// Smaller clusters (small or far objects) are fitted with one start and no hull: the
  /// hull's fixed cost (its 128 x 128 field) and the three starts would take a frame with
  /// many of them over its time (docs/scene.md).
  std::size_t frame_hull_min_points = 1000;
  /// A cluster at least part_fraction of whose points lie inside the solid fitted to a
  /// larger object next to it in the image, grown by part_margin (radially: F^(e1/2) <=
  /// 1 + part_margin), is a piece of that object (a fragment the depth-step rule cut off
  /// it), not an object of its own: it joins it unfitted (fit_scene_object,
  /// SceneObject::part_of). Only objects fitted with the frame's hull host parts. 0 turns
  /// it off. Distinct objects have only a few percent of their points inside a
  /// neighbour's grown solid, fragments most of theirs (docs/scene.md).
  double part_fraction = 0.5;
  double part_margin = 0.05;
};

/// Ok, or Errc::invalid_argument naming the first option out of its domain.
Status validate(const SceneOptions& o);

/// Why a frame has the objects it has.
enum class SceneOutcome : std::uint8_t {
  objects_found,     ///< at least one object was fitted
  no_valid_points,   ///< no pixel has a valid depth
  no_plane,          ///< no plane satisfies the orientation and size conditions
  nothing_on_plane,  ///< a plane, but no graspable cluster on it (see the reject counts)
};
const char* to_string(SceneOutcome o) noexcept;

/// One object: its cluster and its fit.
struct SceneObject {
  FitResult fit{};  ///< placed on the plane (place_on_plane); its error measured for the placed solid
  bool fitted = false;      ///< false: the fit failed with fit_error (the cluster is kept), or part_of >= 0
  Error fit_error{};
  std::size_t points = 0;   ///< pixels of the cluster (what its fit saw)
  /// Pixels of the clusters that joined it as parts (fit_scene_object): the object has
  /// points + part_points pixels, all labelled as it, inside its pixel box.
  std::size_t part_points = 0;
  /// >= 0: this cluster lies inside the fitted solid of that object and joined it
  /// (fit_scene_object): it is not an object of its own and is never fitted; its pixels
  /// carry that object's label. -1: an object of its own.
  std::int32_t part_of = -1;
  int u0 = 0, v0 = 0, u1 = 0, v1 = 0;  ///< pixel bounding box, inclusive
  std::size_t first = 0;    ///< its points are SceneWorkspace::cluster_points[first, first + points)
  std::int32_t label = -1;  ///< its pixels' value in SceneWorkspace::label
  double base_height = 0;   ///< height of its lowest point above the plane (m)
  double top_height = 0;    ///< height of its highest point above the plane (m)
  /// Camera-frame box of its pixels' points, its parts' included (lo.z(): its nearest
  /// reading).
  Vec3f lo = Vec3f::Zero(), hi = Vec3f::Zero();
};

/// Pixel labels of SceneWorkspace::label (>= 0: the index of the object in the result).
inline constexpr std::int32_t kLabelInvalid = -1;     ///< no valid depth
inline constexpr std::int32_t kLabelPlane = -2;       ///< table-plane inlier
inline constexpr std::int32_t kLabelBackground = -3;  ///< valid, not part of an object
inline constexpr std::int32_t kLabelRejected = -4;    ///< in a cluster that was rejected

struct SceneResult {
  SceneOutcome outcome = SceneOutcome::no_valid_points;
  bool has_plane = false;
  ScenePlane plane{};
  FixedVector<SceneObject, capacity::kMaxSceneObjects> objects;
  std::size_t valid_points = 0;     ///< pixels with a valid depth
  std::size_t clusters = 0;         ///< connected components above the plane
  std::size_t rejected_small = 0;   ///< fewer than min_cluster_points
  std::size_t rejected_large = 0;   ///< more than max_cluster_points or wider than max_object_extent
  std::size_t rejected_unsupported = 0;  ///< centre not over the plane's inliers
  std::size_t dropped_capacity = 0;  ///< graspable, beyond kMaxSceneObjects or kMaxSceneComponents
  void reset() {
    outcome = SceneOutcome::no_valid_points;
    has_plane = false;
    plane = ScenePlane{};
    objects.clear();
    valid_points = clusters = rejected_small = rejected_large = rejected_unsupported =
        dropped_capacity = 0;
  }
};

/// Scratch memory of the pipeline. Create once (large); reuse for every frame.
struct SceneWorkspace {
  Vec3f points[capacity::kMaxFramePixels];          ///< depth_to_points' output
  float height[capacity::kMaxFramePixels];          ///< signed distance to the plane (NaN: invalid)
  float inv_z[capacity::kMaxFramePixels];           ///< 1 / z (NaN: invalid), for the crease test
  std::int32_t label[capacity::kMaxFramePixels];    ///< kLabel* or object index, per pixel
  std::uint32_t queue[capacity::kMaxFramePixels];   ///< flood-fill queue
  /// find_table_plane's list of the pixels in the object band above the plane, or in the
  /// lower grow band (the candidates of segment_objects), in scan order; above_count of them.
  std::uint32_t above[capacity::kMaxFramePixels];
  std::size_t above_count = 0;
  std::size_t valid_points = 0;                     ///< pixels with a reading (find_table_plane)
  std::uint8_t crease[capacity::kMaxFramePixels];   ///< 1: on a concave crease
  Vec3f cluster_points[capacity::kMaxFramePixels];  ///< objects' points, object after object
  Vec3f samples[capacity::kMaxPlaneSamples];        ///< plane search lattice
  float sample_band[capacity::kMaxPlaneSamples];
  std::uint8_t sample_inlier[capacity::kMaxPlaneSamples];
  Eigen::Vector2f hull_in[capacity::kMaxPlaneSamples];  ///< inliers in plane coordinates
  Eigen::Vector2f hull[capacity::kMaxPlaneSamples + 1]; ///< their convex hull, counter-clockwise
  std::size_t hull_size = 0;
  Vec3d plane_origin = Vec3d::Zero();  ///< plane coordinates: (p - origin) . (e1, e2)
  Vec3d plane_e1 = Vec3d::UnitX(), plane_e2 = Vec3d::UnitY();
  struct Component {
    std::uint32_t count;
    std::int32_t u0, v0, u1, v1;
    Vec3f lo, hi;      ///< camera-frame box
    Vec3d sum;         ///< of the points
    float min_height, max_height;
    std::int32_t object;  ///< object index or a kLabel* when rejected
  };
  Component components[capacity::kMaxSceneComponents];
  std::size_t component_count = 0;
  FitWorkspace fit;
  float occluded_u[capacity::kMaxOccludedDirections];  ///< fit_object's occluded directions
  float occluded_v[capacity::kMaxOccludedDirections];
};

static_assert(sizeof(SceneWorkspace) < 24u * 1024u * 1024u, "SceneWorkspace grew: update the docs");

/// Converts a depth image into an organised cloud in ws.points. Samples outside
/// [min_depth, max_depth], zero, or 2047 (raw Kinect) become NaN.
/// \return the view of ws.points, or Errc::invalid_argument for an empty image, a sample
///   count other than width * height or absurd intrinsics, Errc::capacity_exceeded above
///   kMaxFramePixels. Allocation: none.
Result<OrganisedCloud> depth_to_points(const DepthImage& image, const Intrinsics& k,
                                       const SceneOptions& options, SceneWorkspace& ws);
/// The same for a float image in metres (0 or NaN = no reading).
Result<OrganisedCloud> depth_to_points(std::span<const float> depth_m, int width, int height,
                                       const Intrinsics& k, const SceneOptions& options,
                                       SceneWorkspace& ws);

/// Finds the table plane and fills ws.height, ws.label (invalid / plane / background),
/// ws.valid_points, the plane's inlier hull and ws.above (the pixels in the object band,
/// from the object_height_* and max_height options: segment_objects' candidates).
/// \return Errc::not_found when no valid pixel or no plane meets the conditions (the
///   labels are still filled), Errc::invalid_argument for a malformed view. Allocation:
///   none.
Result<ScenePlane> find_table_plane(const OrganisedCloud& cloud, const SceneOptions& options,
                                    SceneWorkspace& ws);

/// Clusters the pixels above `plane` (after find_table_plane on the same cloud and
/// options: it uses ws.height and the candidate list ws.above) and fills out.objects
/// (unfitted, largest first), their points in ws.cluster_points, ws.label and the reject
/// counts. Allocation: none.
Status segment_objects(const OrganisedCloud& cloud, const ScenePlane& plane,
                       const SceneOptions& options, SceneWorkspace& ws, SceneResult& out);

/// A window of pixels, inclusive.
struct PixelBox {
  int u0 = 0, v0 = 0, u1 = -1, v1 = -1;
};

/// The directions around an object where the view does not show free space (something
/// stood in front of it, or a reading may be the object itself), which its fit's hull
/// counts as inside the silhouette (MultiscaleOptions::occluded): in the window the
/// hull's grid covers (`box`, the object's pixel box, grown by 30 % of its larger side),
/// the pixels labelled as another object (label >= 0, not `self`) nearer than `zmax` - 1 cm,
/// and any other valid pixel (background, rejected specks) nearer than `zmax` + 1 cm: at
/// the object's depth it may be the object itself (its flying pixels, specks the
/// segmentation cut off); only a reading behind the object shows the ray passed its
/// place. Plane and invalid pixels are evidence of free space (the table is below the
/// object; a shadow is where the projector's light was blocked). `labels` has one value
/// per pixel of `frame` (kLabel* or an object index); zmax: the depth of the object's
/// farthest point. Writes x/z and y/z into u and v: every pixel of the window that qualifies, or
/// those of every stride-th pixel when the window holds more pixels than u and v.
/// Returns them (empty for a malformed frame). Allocation: none.
OccludedDirections occluded_directions(const OrganisedCloud& frame, std::span<const std::int32_t> labels,
                                       std::int32_t self, const PixelBox& box, float zmax,
                                       std::span<float> u, std::span<float> v);

/// Places a solid fitted to an object whose lowest point lies base_height above the plane
/// as the scene does after each fit: standing on the plane (base_height <
/// SceneOptions::support_contact), it rests on it, its top kept (rest_max_gap, rest_on);
/// then, with never_below_plane, whatever still passes below is lifted onto it
/// (lift_onto). Public so that the evaluation treats its reference fits alike.
/// Allocation: none.
void place_on_plane(Superquadric& sq, const ScenePlane& plane, double base_height, const SceneOptions& options);

/// Fits one object of a segment_objects result on `cloud` (the frame it came from: with
/// SceneOptions::frame_hull the fit's hull looks at the pixels around the object). A
/// failed fit is recorded in the object (fitted = false, fit_error), never an error of the
/// frame. Allocation: none.
void fit_object(const OrganisedCloud& cloud, const ScenePlane& plane, const SceneOptions& options,
                SceneWorkspace& ws, SceneObject& object);

/// Object j of `out` (after the objects before it): it joins, as a part, the first
/// object before it that was fitted with the frame's hull (SceneOptions::frame_hull, at
/// least frame_hull_min_points), whose pixel box touches its own (within 2 px) and whose
/// solid holds enough of its points (SceneOptions::part_fraction, part_margin; judged on
/// an even subsample of at most 256 of them); otherwise it is fitted (fit_object). A part
/// is not fitted: its part_of names the object, whose part_points, pixel box, camera-frame
/// box and heights grow by it and whose label its pixels take. Nothing happens for j out
/// of range or an object that is already a part. Allocation: none.
void fit_scene_object(const OrganisedCloud& cloud, const ScenePlane& plane, const SceneOptions& options,
                      SceneWorkspace& ws, SceneResult& out, std::size_t j);

/// fit_scene_object for every object of `out`, in order. Allocation: none.
void fit_objects(const OrganisedCloud& cloud, const ScenePlane& plane, const SceneOptions& options,
                 SceneWorkspace& ws, SceneResult& out);

/// Sets out.outcome from its plane and objects (after the stages run one by one).
void conclude(SceneResult& out);

/// The objects of `out` that are objects of their own (not parts that joined one).
std::size_t own_objects(const SceneResult& out) noexcept;

/// All stages. \return Errc::invalid_argument / capacity_exceeded for malformed input or
///   options; otherwise ok, with out.outcome saying what was found. Allocation: none.
Status analyse_scene(const OrganisedCloud& cloud, const SceneOptions& options,
                     SceneWorkspace& ws, SceneResult& out);

/// Estimates pinhole intrinsics from an organised cloud by least squares on
/// u = fx x/z + cx, v = fy y/z + cy over its valid pixels. \return Errc::too_few_points
///   with fewer than 100 valid pixels, Errc::degenerate when a fit is singular.
Result<Intrinsics> estimate_intrinsics(const OrganisedCloud& cloud);

}  // namespace sqpose::scene
