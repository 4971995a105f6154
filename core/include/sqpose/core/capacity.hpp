// SPDX-License-Identifier: BSD-3-Clause
// Every capacity of core/ in one place. Workspaces are sized from these at set-up; after
// that no core function allocates. Raising a number raises the memory of the workspace
// that uses it (see the static_asserts beside each workspace).
#pragma once

#include <cstddef>

namespace sqpose::capacity {

/// Points of one object cloud a fit accepts (a Kinect v1 frame has 307,200 pixels).
inline constexpr std::size_t kMaxCloudPoints = 307'200;

/// Occupied voxels one voxelisation can hold. Above this the grid reports
/// Errc::capacity_exceeded and the fit moves to a coarser voxel size.
inline constexpr std::size_t kMaxVoxels = 16'384;

/// Hash slots of the voxel grid (a power of two, at least 2x kMaxVoxels for short probes).
inline constexpr std::size_t kVoxelHashSlots = 32'768;

/// Scales of the multi-scale fit (the paper uses 2 to 4).
inline constexpr std::size_t kMaxScales = 16;

/// Points sampled (evenly, deterministically) to measure a cloud's robust extent.
inline constexpr std::size_t kQuantileSamples = 1024;

/// Points the PCA of a fit's starts sees: an even subsample of the cloud, at most this many.
inline constexpr std::size_t kPcaSamples = 4096;

/// Cells per side of the silhouette grid of a fit (SilhouetteField: 5 bytes a cell).
inline constexpr std::size_t kSilhouetteSide = 128;

/// Points that draw a fit's silhouette: an even subsample of the cloud, at most this many.
inline constexpr std::size_t kSilhouettePoints = 8192;

/// Points of the multi-scale fit's evaluation set (the eq. 4 error after each scale):
/// the finest voxel centroids, evenly subsampled down to this many when there are more.
inline constexpr std::size_t kMaxEvalPoints = 512;

/// Levenberg-Marquardt iterations per solve (a hard cap: no fit can hang).
inline constexpr int kMaxLmIterations = 200;

/// Characters of an error's context (Error::context: which file, line, key or device,
/// and the offending value). Longer text is cut and ends in "...".
inline constexpr std::size_t kErrorContextChars = 160;

static_assert(kPcaSamples <= kMaxVoxels, "the PCA subsample uses the fit's voxel-set arrays");
static_assert((kVoxelHashSlots & (kVoxelHashSlots - 1)) == 0, "slots must be a power of two");
static_assert(kVoxelHashSlots >= 2 * kMaxVoxels, "keep the hash load factor at most 0.5");

// ---- Scene (core/scene: depth frame -> support plane -> object clusters -> fits) ----

/// Pixels of one depth frame (640 x 480 Kinect v1; any width x height up to this).
inline constexpr std::size_t kMaxFramePixels = 307'200;

/// Points of the support-plane search: valid pixels on a regular lattice, at most this many.
inline constexpr std::size_t kMaxPlaneSamples = 4096;

/// Connected components one frame may produce before the size filter (most are specks).
inline constexpr std::size_t kMaxSceneComponents = 8192;

/// Objects (accepted clusters, each fitted) reported per frame; the largest are kept.
inline constexpr std::size_t kMaxSceneObjects = 32;

/// Points of one object cluster; larger clusters are not graspable and are rejected.
inline constexpr std::size_t kMaxClusterPoints = 120'000;
/// Directions in front of one object that the scene hands its fit (the neighbours'
/// pixels around it, SceneOptions::frame_hull); an even subsample when there are more.
inline constexpr std::size_t kMaxOccludedDirections = 16'384;

static_assert(kMaxClusterPoints <= kMaxCloudPoints, "a cluster must fit the fit's workspace");
static_assert(kMaxPlaneSamples <= kMaxFramePixels, "plane samples come from the frame");

}  // namespace sqpose::capacity
