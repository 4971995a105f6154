// SPDX-License-Identifier: BSD-3-Clause
// Proves the zero for the scene pipeline: after the SceneWorkspace exists, converting a
// 640x480 frame, finding the plane, clustering and fitting every object allocate nothing,
// and neither do the frames that end without objects or with a part joining an object.
#include <gtest/gtest.h>

#include <memory>
#include <vector>

#include "alloc_counter.hpp"
#include "scene_frames.hpp"
#include "sqpose/core/scene/scene.hpp"
#include "sqpose/synth/kinect.hpp"

namespace sqpose {
namespace {

TEST(SceneAllocation, AWholeFrameAllocatesNothing) {
  auto ws = std::make_unique<scene::SceneWorkspace>();
  auto res = std::make_unique<scene::SceneResult>();
  const synth::KinectModel cam;
  const synth::DepthFrame f = synth::render(test::two_objects(), cam, 11);
  std::vector<std::uint16_t> mm(f.depth.size());
  for (std::size_t i = 0; i < mm.size(); ++i) mm[i] = static_cast<std::uint16_t>(f.depth[i] * 1000.0f + 0.5f);
  const std::vector<float> empty(f.depth.size(), 0.0f);
  const scene::SceneOptions opt;
  for (int round = 0; round < 2; ++round) {
    test::AllocationScope scope;
    auto cloud = scene::depth_to_points(f.depth, f.width, f.height, test::intrinsics_of(cam), opt, *ws);
    ASSERT_TRUE(cloud);
    ASSERT_TRUE(scene::analyse_scene(*cloud, opt, *ws, *res).ok());
    EXPECT_EQ(res->objects.size(), 2u);
    auto cloud16 = scene::depth_to_points({mm, f.width, f.height}, test::intrinsics_of(cam), opt, *ws);
    ASSERT_TRUE(cloud16);
    ASSERT_TRUE(scene::analyse_scene(*cloud16, opt, *ws, *res).ok());
    EXPECT_EQ(res->objects.size(), 2u);
    auto none = scene::depth_to_points(empty, f.width, f.height, test::intrinsics_of(cam), opt, *ws);
    ASSERT_TRUE(none);
    ASSERT_TRUE(scene::analyse_scene(*none, opt, *ws, *res).ok());
    EXPECT_EQ(res->outcome, scene::SceneOutcome::no_valid_points);
    EXPECT_EQ(scope.count(), 0) << "round " << round;
  }
}

// A frame where a cluster joins a fitted object as a part (fit_scene_object's other path).
TEST(SceneAllocation, AFrameWithAPartAllocatesNothing) {
  auto ws = std::make_unique<scene::SceneWorkspace>();
  auto res = std::make_unique<scene::SceneResult>();
  const synth::KinectModel cam = test::ideal_camera();
  std::vector<std::size_t> patch;
  const synth::DepthFrame f = test::box_with_sunken_patch(cam, patch);
  const scene::SceneOptions opt;
  for (int round = 0; round < 2; ++round) {
    test::AllocationScope scope;
    auto cloud = scene::depth_to_points(f.depth, f.width, f.height, test::intrinsics_of(cam), opt, *ws);
    ASSERT_TRUE(cloud);
    ASSERT_TRUE(scene::analyse_scene(*cloud, opt, *ws, *res).ok());
    ASSERT_EQ(res->objects.size(), 2u);
    EXPECT_EQ(res->objects[1].part_of, 0);
    EXPECT_EQ(scope.count(), 0) << "round " << round;
  }
}

}  // namespace
}  // namespace sqpose
