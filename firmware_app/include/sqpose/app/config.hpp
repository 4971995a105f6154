// SPDX-License-Identifier: BSD-3-Clause
// The daemon's configuration: an INI file (parsed with inih, Debian's libinih) with the CAN
// link, the depth source, the camera, the GPIO line names, the depth intrinsics, the
// extrinsics camera -> arm base, the scene capacities and the timeouts. Every key has a
// default; unknown sections or keys, malformed values and values outside their domain are
// errors that name the file, the line and the key. firmware_app/sqposed.conf documents
// every key. Parsing allocates (start-up only).
#pragma once

#include <cstdint>
#include <span>
#include <string>
#include <string_view>

#include "sqpose/core/protocol/arm_protocol.hpp"
#include "sqpose/core/scene/scene.hpp"
#include "sqpose/core/types.hpp"

namespace sqpose::app {

enum class DepthKind : std::uint8_t { kinect, replay, sim };

struct Config {
  // [can]
  std::string can_interface = "can0";
  protocol::MessageIds ids{};
  // [depth]
  DepthKind depth = DepthKind::kinect;
  std::string kinect_serial;   ///< empty: the first Kinect found
  std::string replay_dir;      ///< depth = replay: a fakenect recording
  bool replay_loop = true;
  int frame_timeout_ms = 500;  ///< no depth frame for this long -> depth sensor fault
  /// A frame with more transport packets lost than this is not analysed (counted; the
  /// request waits for the next frame). Kinect v1: 242 packets a frame, so 24 is ~10 %.
  /// Below it, a target next to a lost packet's blank rows is not sent either.
  int max_lost_packets = 24;
  /// The nearest depth the sensor reads (m; Kinect v1: about 0.5). A target whose nearest
  /// reading lies within 1 cm of it may go on nearer than the sensor sees: what is seen is
  /// a fragment (a box's far edge, a can's back rim), and the fit of a fragment is not the
  /// object's pose, so it is not sent (the request waits for the next frame). 0: no limit.
  double near_limit_m = 0.5;
  // [camera] Opened at start-up when a device is named; its frames are dequeued and the
  // latest one kept (for tracking); a failure or this long without a frame is a camera
  // fault (DEGRADED), retried with back-off from 100 ms doubling to retry_max_ms.
  std::string camera_device;   ///< empty or "none": no colour camera
  int camera_width = 640;
  int camera_height = 480;
  bool camera_grey = false;    ///< false: YUYV
  int camera_frame_timeout_ms = 1000;
  int camera_retry_max_ms = 3200;
  // [gpio]
  std::string estop_line = "SQ_ESTOP";   ///< empty: no e-stop input
  std::string led_line = "SQ_STATUS_LED";  ///< empty: no status LED
  // [intrinsics]
  bool intrinsics_from_device = true;  ///< the depth source's calibration
  scene::Intrinsics intrinsics{};      ///< used when intrinsics_from_device is false
  // [extrinsics]  base_T_camera: a camera point p is R p + t in the arm base frame
  Mat3d base_R_camera = Mat3d::Identity();
  Vec3d base_t_camera = Vec3d::Zero();
  // [scene] The scene pipeline's defaults, the ones docs/scene.md measures. The
  // support-plane prior among them stays off here too: with the frame's hull and the
  // resting after the fit it only costs accuracy (docs/scene.md, "Considered and not
  // adopted").
  scene::SceneOptions scene{};
  /// [scene] up = camera | base. Where the support plane's "up" comes from: the camera's
  /// -y (camera, the default: any mount that looks down at a table, hence the wide
  /// max_tilt_deg of 75) or the arm base's z through the extrinsics (base: the table is
  /// level in the base frame, so a narrow max_tilt_deg rejects walls and furniture that
  /// a wide cone around an unknown pitch lets through). scene_options() applies it.
  bool up_from_base = false;
  // [timeouts]
  int status_period_ms = protocol::kStatusPeriodMs;
  int controller_lost_ms = protocol::kControllerLostMs;
  int default_result_timeout_ms = protocol::kDefaultResultTimeoutMs;
  // [models]
  std::string models_path = "/var/lib/sqpose/models.txt";
  int model_slots = 8;
};

inline constexpr int kMaxModelSlots = 15;

/// Largest configuration file load_config() reads (the shipped one is under 2 KB).
inline constexpr std::uintmax_t kMaxConfigBytes = 1u << 20;

/// Reads `path` over the defaults. \return the configuration, or Errc::not_found (no such
/// file) / Errc::invalid_argument, the error's context saying "FILE:LINE: [section] key:
/// why" (or "FILE: why" for a file that is not regular, is larger than kMaxConfigBytes or
/// fails validate()); message() is that text.
Result<Config> load_config(const std::string& path);
/// The same for a configuration given as text (`name` is used in messages).
Result<Config> parse_config(const std::string& text, const std::string& name);
/// Cross-field checks (timeouts against each other, capacities against capacity.hpp, the
/// scene options' domains). \return ok or an error (Errc::invalid_argument, or the scene
/// options' code) whose context says which setting and why, e.g. "[depth] source = replay
/// needs replay_dir".
Status validate(const Config& c);

/// One configuration key, a row of the parser's table: its section and name, the range an
/// integer or number key accepts (lo..hi), how its value is set, and what it is.
struct ConfigKey {
  std::string_view section;
  std::string_view key;
  double lo = 0, hi = 0;
  /// Reads `value` into `c`. \return "" or why the value is refused (the message's text
  /// after "FILE:LINE: [section] key: ").
  std::string (*set)(const ConfigKey& k, std::string_view value, Config& c) = nullptr;
  std::string_view what;
};
/// Every key the configuration has, in the order firmware_app/sqposed.conf documents them.
std::span<const ConfigKey> config_keys() noexcept;

/// The scene options the daemon runs with: c.scene, its up_hint the base frame's z seen
/// from the camera (the third row of base_R_camera) when c.up_from_base.
scene::SceneOptions scene_options(const Config& c);

/// One line per setting, as `--check-config` prints it.
std::string describe(const Config& c);

}  // namespace sqpose::app
