// SPDX-License-Identifier: BSD-3-Clause
// The daemon's configuration: defaults, the shipped example, and a clear error (file, line,
// section, key) for every kind of bad input.
#include <gtest/gtest.h>

#include <algorithm>
#include <cctype>
#include <cstdio>
#include <fstream>
#include <numbers>
#include <set>
#include <string_view>
#include <utility>

#include "sqpose/app/config.hpp"

namespace sqpose::app {
namespace {

/// The error's message, "" for a configuration.
std::string said(const Result<Config>& c) { return c ? std::string() : std::string(message(c.error()).view()); }

/// Parses `text` as the file "t.conf"; `err` gets what the error says ("" when it parses).
Result<Config> parse(const std::string& text, std::string& err) {
  auto c = parse_config(text, "t.conf");
  err = said(c);
  return c;
}

TEST(Config, EmptyTextGivesTheDefaults) {
  std::string err;
  auto c = parse("", err);
  ASSERT_TRUE(c) << err;
  EXPECT_EQ(c->can_interface, "can0");
  EXPECT_EQ(c->ids.base, 0x680);
  EXPECT_EQ(c->depth, DepthKind::kinect);
  EXPECT_EQ(c->controller_lost_ms, 300);
  EXPECT_EQ(c->status_period_ms, 100);
  EXPECT_EQ(c->model_slots, 8);
}

TEST(Config, TheShippedExampleIsValidAndSaysTheDefaults) {
  std::string err;
  auto c = load_config(std::string(SQPOSE_SOURCE_DIR) + "/firmware_app/sqposed.conf");
  ASSERT_TRUE(c) << said(c);
  auto d = parse("", err);
  EXPECT_EQ(describe(*c), describe(*d));
}

TEST(Config, CameraAndDepthLossKeys) {
  std::string err;
  auto c = parse("[camera]\ndevice = /dev/v4l/by-id/usb-cam\nwidth = 320\nheight = 240\nformat = grey\n"
                 "frame_timeout_ms = 400\nretry_max_ms = 10000\n[depth]\nmax_lost_packets = 5\nnear_limit_m = 0.45\n",
                 err);
  ASSERT_TRUE(c) << err;
  EXPECT_EQ(c->camera_device, "/dev/v4l/by-id/usb-cam");
  EXPECT_EQ(c->camera_width, 320);
  EXPECT_EQ(c->camera_height, 240);
  EXPECT_TRUE(c->camera_grey);
  EXPECT_EQ(c->camera_frame_timeout_ms, 400);
  EXPECT_EQ(c->camera_retry_max_ms, 10000);
  EXPECT_EQ(c->max_lost_packets, 5);
  EXPECT_DOUBLE_EQ(c->near_limit_m, 0.45);
  EXPECT_NE(describe(*c).find("depth.near_limit_m = 0.45"), std::string::npos) << describe(*c);
  EXPECT_DOUBLE_EQ(parse("", err)->near_limit_m, 0.5);  // the Kinect v1's
  EXPECT_FALSE(parse("[depth]\nnear_limit_m = -0.1\n", err));
  EXPECT_NE(err.find("t.conf:2: [depth] near_limit_m"), std::string::npos) << err;
  EXPECT_NE(describe(*c).find("camera.format = 320x240 grey"), std::string::npos);
  EXPECT_FALSE(parse("[camera]\n\nformat = rgb24\n", err));
  EXPECT_EQ(err, "t.conf:3: [camera] format: 'rgb24' is not yuyv or grey");
  EXPECT_FALSE(parse("[camera]\nretry_max_ms = 50\n", err));
  EXPECT_NE(err.find("t.conf:2: [camera] retry_max_ms"), std::string::npos);
}

TEST(Config, ReadsEverySection) {
  std::string err;
  auto c = parse(
      "[can]\ninterface = can1\nbase_id = 0x300\n"
      "[depth]\nsource = replay\nreplay_dir = /tmp/rec\nreplay_loop = no\nframe_timeout_ms = 700\n"
      "[camera]\ndevice = /dev/video2\n"
      "[gpio]\nestop_line =\nled_line = LED2\n"
      "[intrinsics]\nsource = manual\nfx = 580\nfy = 581\ncx = 320\ncy = 240\n"
      "[extrinsics]\ntranslation_m = 0.1, -0.2, 0.3\nrpy_deg = 0 0 90\n"
      "[scene]\nmin_depth_m = 0.4\nmax_cluster_points = 50000\n"
      "[timeouts]\nstatus_period_ms = 50\ncontroller_lost_ms = 250\nresult_timeout_ms = 800\n"
      "[models]\npath = /var/tmp/m.txt\nslots = 4\n",
      err);
  ASSERT_TRUE(c) << err;
  EXPECT_EQ(c->can_interface, "can1");
  EXPECT_EQ(c->ids.base, 0x300);
  EXPECT_EQ(c->depth, DepthKind::replay);
  EXPECT_FALSE(c->replay_loop);
  EXPECT_EQ(c->frame_timeout_ms, 700);
  EXPECT_EQ(c->camera_device, "/dev/video2");
  EXPECT_TRUE(c->estop_line.empty());
  EXPECT_EQ(c->led_line, "LED2");
  EXPECT_FALSE(c->intrinsics_from_device);
  EXPECT_DOUBLE_EQ(c->intrinsics.fy, 581);
  EXPECT_TRUE(c->base_t_camera.isApprox(Vec3d(0.1, -0.2, 0.3)));
  EXPECT_NEAR((c->base_R_camera * Vec3d::UnitX() - Vec3d::UnitY()).norm(), 0.0, 1e-12);
  EXPECT_DOUBLE_EQ(c->scene.min_depth, 0.4);
  EXPECT_EQ(c->scene.max_cluster_points, 50000u);
  EXPECT_EQ(c->status_period_ms, 50);
  EXPECT_EQ(c->models_path, "/var/tmp/m.txt");
  EXPECT_EQ(c->model_slots, 4);
}

TEST(Config, UpComesFromTheCameraOrFromTheBaseThroughTheExtrinsics) {
  std::string err;
  // The default: the camera's -y and the wide cone, whatever the extrinsics say.
  auto c = parse("[extrinsics]\nrpy_deg = 0 30 0\n", err);
  ASSERT_TRUE(c) << err;
  EXPECT_FALSE(c->up_from_base);
  EXPECT_TRUE(scene_options(*c).up_hint.isApprox(Vec3d(0, -1, 0)));
  EXPECT_DOUBLE_EQ(scene_options(*c).max_tilt_deg, 75.0);
  // up = base: the base's z seen from the camera. A camera pitched down by 45 degrees
  // about the base's y (looking along the base's x, as the simulated board's): its rows
  // give base z = (0, -cos 45, -sin 45) in the camera frame, the table's normal there.
  c = parse("[scene]\nup = base\nmax_tilt_deg = 25\n", err);
  ASSERT_TRUE(c) << err;
  EXPECT_TRUE(c->up_from_base);
  const double s = std::sin(std::numbers::pi / 4);
  c->base_R_camera.col(0) = Vec3d(0, -1, 0);
  c->base_R_camera.col(1) = Vec3d(-s, 0, -s);
  c->base_R_camera.col(2) = Vec3d(s, 0, -s);
  const scene::SceneOptions o = scene_options(*c);
  EXPECT_NEAR((o.up_hint - Vec3d(0, -s, -s)).norm(), 0.0, 1e-12);
  EXPECT_DOUBLE_EQ(o.max_tilt_deg, 25.0);
  // The camera point straight above the camera in the base frame maps to the base's z.
  EXPECT_NEAR((c->base_R_camera * o.up_hint - Vec3d::UnitZ()).norm(), 0.0, 1e-12);
  EXPECT_NE(describe(*c).find("scene.up = base (the extrinsics' z), max_tilt_deg 25"), std::string::npos)
      << describe(*c);
  EXPECT_FALSE(parse("[scene]\nup = sky\n", err));
  EXPECT_EQ(err, "t.conf:2: [scene] up: 'sky' is not camera or base");
  EXPECT_FALSE(parse("[scene]\nmax_tilt_deg = 0\n", err));
  EXPECT_NE(err.find("t.conf:2: [scene] max_tilt_deg"), std::string::npos) << err;
  EXPECT_FALSE(parse("[scene]\nmax_tilt_deg = 120\n", err));
}

TEST(Config, BadInputNamesFileLineAndKey) {
  struct Case {
    const char* text;
    const char* expect;
  } cases[] = {
      {"[can]\nbase_id = 0x681\n", "t.conf:2: [can] base_id: CAN base id must be a multiple of 0x10"},
      {"[can]\nbase_id = banana\n", "t.conf:2: [can] base_id: 'banana' is not an 11-bit identifier"},
      {"\n[depth]\nsource = lidar\n", "t.conf:3: [depth] source: 'lidar' is not one of kinect, replay, sim"},
      {"[depth]\nframe_timeout_ms = 5\n", "t.conf:2: [depth] frame_timeout_ms: '5' is not an integer in 50..60000"},
      {"[nope]\nx = 1\n", "t.conf:2: [nope] x: unknown section"},
      {"[can]\nbitrate = 500000\n", "t.conf:2: [can] bitrate: unknown key"},
      {"[can]\nthis line has no equals sign\n", "t.conf:2: malformed line"},
      {"[extrinsics]\nrpy_deg = 1 2\n", "t.conf:2: [extrinsics] rpy_deg: three angles"},
      {"[intrinsics]\nfx = nan\n", "t.conf:2: [intrinsics] fx: 'nan' is not a number"},
      {"[depth]\nsource = replay\n", "t.conf: [depth] source = replay needs replay_dir"},
      {"[timeouts]\ncontroller_lost_ms = 150\n", "t.conf: [timeouts] controller_lost_ms must be at least two"},
      {"[scene]\nmin_depth_m = 5\nmax_depth_m = 2\n", "t.conf: [scene] min_depth_m must be below max_depth_m"},
      {"[models]\nslots = 16\n", "t.conf:2: [models] slots: '16' is not an integer in 1..15"},
  };
  for (const Case& k : cases) {
    std::string err;
    auto c = parse(k.text, err);
    EXPECT_FALSE(c) << k.text;
    EXPECT_EQ(err.rfind(k.expect, 0), 0u) << "got: " << err;
  }
}

TEST(Config, MissingFileIsNotFound) {
  auto c = load_config("/nonexistent/sqposed.conf");
  ASSERT_FALSE(c);
  EXPECT_EQ(c.error().code, Errc::not_found);
  EXPECT_EQ(said(c), "/nonexistent/sqposed.conf: cannot open the configuration file");
}

TEST(Config, TheErrorIsItsContextWithTheCodeOfItsKind) {
  std::string err;
  auto c = parse("[camera]\nformat = rgb24\n", err);
  ASSERT_FALSE(c);
  EXPECT_EQ(c.error().code, Errc::invalid_argument);
  EXPECT_EQ(c.error().context.view(), "t.conf:2: [camera] format: 'rgb24' is not yuyv or grey");
  EXPECT_EQ(err, c.error().context.view()) << "no detail appended";
  Config bad;
  bad.depth = DepthKind::replay;
  const Status s = validate(bad);
  EXPECT_EQ(s.code(), Errc::invalid_argument);
  EXPECT_EQ(std::string(s.message().view()), "[depth] source = replay needs replay_dir");
  bad = Config{};
  bad.scene.max_tilt_deg = 0;  // scene::validate's own refusal, named as the [scene] section's
  EXPECT_EQ(std::string(validate(bad).message().view()), "[scene] max_tilt_deg must be in (0, 90]");
  EXPECT_TRUE(validate(Config{}).ok());
}

TEST(Config, EveryKeyOfTheTableIsDocumentedInTheShippedExampleInItsSection) {
  std::ifstream in(std::string(SQPOSE_SOURCE_DIR) + "/firmware_app/sqposed.conf");
  ASSERT_TRUE(in);
  std::string line, section;
  std::set<std::pair<std::string, std::string>> documented;  // (section, key), "# key = " too
  while (std::getline(in, line)) {
    if (line.size() > 2 && line.front() == '[' && line.back() == ']') section = line.substr(1, line.size() - 2);
    std::string_view l(line);
    if (l.rfind("# ", 0) == 0) l.remove_prefix(2);
    const std::string_view key = l.substr(0, l.find(" ="));
    const bool is_key = key.size() < l.size() && !key.empty() &&
                        std::all_of(key.begin(), key.end(), [](char ch) { return std::islower(ch) || ch == '_'; });
    if (is_key) documented.emplace(section, key);
  }
  std::set<std::pair<std::string, std::string>> keys;
  for (const ConfigKey& k : config_keys()) {
    SCOPED_TRACE(std::string(k.section) + "." + std::string(k.key));
    EXPECT_TRUE(keys.emplace(k.section, k.key).second) << "a key twice in the table";
    EXPECT_NE(k.set, nullptr);
    EXPECT_FALSE(k.what.empty());
    EXPECT_EQ(documented.count({std::string(k.section), std::string(k.key)}), 1u) << "not in sqposed.conf";
  }
  EXPECT_EQ(keys, documented) << "sqposed.conf documents a key the parser does not know";
  EXPECT_FALSE(keys.empty());
}

TEST(Config, TheRangeOfAnIntegerOrNumberKeyIsItsRowsBounds) {
  for (const ConfigKey& k : config_keys()) {
    if (k.lo == k.hi) continue;  // not a key with a range
    if (k.key == "base_id") continue;  // also a multiple of 0x10 (BadInputNamesFileLineAndKey)
    // "[section] key", as a file writes it and as a message names it
    const std::string section = std::string("[").append(k.section).append("]");
    const std::string named = std::string(section).append(" ").append(k.key).append(": ");
    SCOPED_TRACE(named);
    auto text = [&](double v) {
      char b[64];
      std::snprintf(b, sizeof b, "%.17g", v);
      return std::string(section).append("\n").append(k.key).append(" = ").append(b).append("\n");
    };
    std::string err;
    // The bounds themselves parse (cross-field checks aside), just beyond them does not.
    (void)parse(text(k.lo), err);
    EXPECT_EQ(err.find(named), std::string::npos) << err;
    (void)parse(text(k.hi), err);
    EXPECT_EQ(err.find(named), std::string::npos) << err;
    EXPECT_FALSE(parse(text(k.hi + 1), err));
    EXPECT_EQ(err.rfind("t.conf:2: " + named + "'", 0), 0u) << err;
  }
}

}  // namespace
}  // namespace sqpose::app
