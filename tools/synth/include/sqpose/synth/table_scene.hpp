// SPDX-License-Identifier: BSD-3-Clause
// Synthetic multi-object scenes: 2-6 superquadrics resting on a table, some touching each
// other and partly occluding each other, rendered as one full Kinect-v1 frame (kinect.hpp)
// with the exact solids and a per-pixel object label as ground truth, and the scoring of
// a segmentation against per-pixel ground truth (also used for the real OSD labels).
// Pure functions of the seed.
#pragma once

#include <cstddef>
#include <cstdint>
#include <span>
#include <vector>

#include "sqpose/core/superquadric/superquadric.hpp"
#include "sqpose/synth/kinect.hpp"

namespace sqpose::synth {

struct TableSceneOptions {
  KinectModel camera{};
  int min_objects = 2, max_objects = 6;
  double min_semi_axis = 0.025, max_semi_axis = 0.08;  ///< each semi-axis (m)
  double min_exponent = 0.1, max_exponent = 1.0;       ///< e1 and e2
  double lying_probability = 0.3;
  double touch_probability = 0.5;  ///< an object is placed against an earlier one
  double spread = 0.22;            ///< object centres within this of the group centre (m)
  double min_distance = 0.7, max_distance = 1.2;  ///< camera to the group centre (m)
  double min_elevation_deg = 35.0, max_elevation_deg = 60.0;
};

/// A rendered scene with its ground truth: scene.objects[k] is seen where frame.label is
/// object_label(k).
struct TableScene {
  Scene scene;
  DepthFrame frame;
  KinectModel camera;
  std::vector<bool> touching;  ///< per object: placed in contact with an earlier one
};

/// The scene of a seed. Objects rest on the table by their exact support distance and do
/// not interpenetrate (separated along the line of their centres by their support
/// distances; "touching" objects are placed exactly at that separation).
TableScene make_table_scene(std::uint64_t seed, const TableSceneOptions& options = {});

/// How well a segmentation matches ground truth, per pixel (Richtsfeld et al., IROS 2012
/// style): an object is found when one cluster holds >= 50 % of the object's pixels and
/// >= 50 % of that cluster's pixels are the object's.
struct SegmentationScore {
  std::size_t objects = 0;          ///< ground-truth objects with at least min_object_pixels
  std::size_t found = 0;
  std::size_t over_segmented = 0;   ///< objects of which >= 2 clusters are >= 50 % made
  std::size_t under_segmented = 0;  ///< clusters holding >= 50 % of each of >= 2 objects
  std::size_t clusters = 0;         ///< clusters given
  std::size_t spurious = 0;         ///< clusters of which < 50 % is any one object
  std::vector<int> match;           ///< per object: the cluster that finds it, or -1
  double found_fraction() const { return objects ? double(found) / double(objects) : 0.0; }
};

/// Scores `cluster` (per pixel: cluster index 0..clusters-1, or < 0) against `truth`
/// (per pixel: object index 0..objects-1, or < 0). Objects with fewer than
/// min_object_pixels pixels are not counted (their match is -1).
SegmentationScore score_segmentation(std::span<const int> truth, int objects,
                                     std::span<const int> cluster, int clusters,
                                     std::size_t min_object_pixels = 1);

}  // namespace sqpose::synth
