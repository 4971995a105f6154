// SPDX-License-Identifier: BSD-3-Clause
// The daemon's INI configuration: see config.hpp and firmware_app/sqposed.conf.
#include "sqpose/app/config.hpp"

#include <ini.h>

#include <algorithm>
#include <charconv>
#include <cmath>
#include <cstdio>
#include <filesystem>
#include <fstream>
#include <numbers>
#include <sstream>
#include <string_view>

#include "sqpose/core/capacity.hpp"

namespace sqpose::app {
namespace {

struct ParseState {
  Config config;
  std::string error;  // the first error, "[section] key: why"
  int error_line = 0;
  int line = 0;
};

bool parse_int(std::string_view s, long long lo, long long hi, long long& v) {
  int base = 10;
  if (s.size() > 2 && s[0] == '0' && (s[1] == 'x' || s[1] == 'X')) {
    s.remove_prefix(2);
    base = 16;
  }
  const auto r = std::from_chars(s.data(), s.data() + s.size(), v, base);
  return r.ec == std::errc() && r.ptr == s.data() + s.size() && v >= lo && v <= hi;
}

bool parse_double(std::string_view s, double& v) {
  const auto r = std::from_chars(s.data(), s.data() + s.size(), v);
  return r.ec == std::errc() && r.ptr == s.data() + s.size() && std::isfinite(v);
}

bool parse_bool(std::string_view s, bool& v) {
  if (s == "true" || s == "yes" || s == "1" || s == "on") return v = true, true;
  if (s == "false" || s == "no" || s == "0" || s == "off") return v = false, true;
  return false;
}

/// Three numbers separated by spaces or commas.
bool parse_vec3(std::string_view s, Vec3d& out) {
  int k = 0;
  std::size_t i = 0;
  while (i < s.size() && k < 3) {
    while (i < s.size() && (s[i] == ' ' || s[i] == ',' || s[i] == '\t')) ++i;
    std::size_t j = i;
    while (j < s.size() && s[j] != ' ' && s[j] != ',' && s[j] != '\t') ++j;
    if (j == i) break;
    double v = 0;
    if (!parse_double(s.substr(i, j - i), v)) return false;
    out[k++] = v;
    i = j;
  }
  while (i < s.size() && (s[i] == ' ' || s[i] == ',' || s[i] == '\t')) ++i;
  return k == 3 && i == s.size();
}

std::string quoted(std::string_view v) {
  // 'value opening a message (appended: g++ 12 warns falsely on "'" + std::string, -Wrestrict)
  return std::string("'").append(v);
}

using Key = const ConfigKey&;
using Value = std::string_view;

// How a value becomes a setting. Each returns "" or why the value is refused.

std::string set_int(Key k, Value v, int& dst) {
  const auto lo = static_cast<long long>(k.lo), hi = static_cast<long long>(k.hi);
  long long i = 0;
  if (!parse_int(v, lo, hi, i)) {
    return quoted(v) + "' is not an integer in " + std::to_string(lo) + ".." + std::to_string(hi);
  }
  dst = static_cast<int>(i);
  return {};
}

std::string set_count(Key k, Value v, std::size_t& dst) {
  int n = 0;
  std::string why = set_int(k, v, n);
  if (why.empty()) dst = static_cast<std::size_t>(n);
  return why;
}

std::string set_number(Key k, Value v, double& dst) {
  double d = 0;
  if (!parse_double(v, d) || d < k.lo || d > k.hi) {
    char range[96];
    std::snprintf(range, sizeof range, "' is not a number in [%g, %g]", k.lo, k.hi);
    return quoted(v) + range;
  }
  dst = d;
  return {};
}

std::string set_bool(Value v, bool& dst) {
  if (!parse_bool(v, dst)) return quoted(v) + "' is not true or false";
  return {};
}

/// One of two words: `a` sets `dst` to `a_is`, `b` to the opposite.
std::string set_either(Value v, const char* a, const char* b, bool a_is, bool& dst) {
  if (v != a && v != b) return quoted(v) + "' is not " + a + " or " + b;
  dst = v == a ? a_is : !a_is;
  return {};
}

std::string set_text(Value v, std::string& dst) {
  dst = v;
  return {};
}

std::string set_can_interface(Key, Value v, Config& c) {
  if (v.empty() || v.size() > 15) return "an interface name of 1..15 characters";
  c.can_interface = v;
  return {};
}

std::string set_can_base_id(Key k, Value v, Config& c) {
  long long i = 0;
  if (!parse_int(v, static_cast<long long>(k.lo), static_cast<long long>(k.hi), i)) {
    return quoted(v) + "' is not an 11-bit identifier";
  }
  c.ids.base = static_cast<std::uint16_t>(i);
  if (!c.ids.validate().ok()) return c.ids.validate().detail();
  return {};
}

std::string set_depth_source(Key, Value v, Config& c) {
  if (v == "kinect") c.depth = DepthKind::kinect;
  else if (v == "replay") c.depth = DepthKind::replay;
  else if (v == "sim") c.depth = DepthKind::sim;
  else return quoted(v) + "' is not one of kinect, replay, sim";
  return {};
}

std::string set_translation(Key, Value v, Config& c) {
  Vec3d t;
  if (!parse_vec3(v, t) || t.cwiseAbs().maxCoeff() > 10.0) return "three numbers (metres, |x| <= 10)";
  c.base_t_camera = t;
  return {};
}

std::string set_rotation(Key, Value v, Config& c) {
  Vec3d rpy;
  if (!parse_vec3(v, rpy) || rpy.cwiseAbs().maxCoeff() > 360.0) return "three angles in degrees (roll pitch yaw)";
  c.base_R_camera = protocol::matrix_from_rpy(rpy * (std::numbers::pi / 180.0));
  return {};
}

std::string set_models_path(Key, Value v, Config& c) {
  if (v.empty()) return "a file path";
  c.models_path = v;
  return {};
}

constexpr double kClusterPointsMax = static_cast<double>(capacity::kMaxClusterPoints);

// Every key: section, key, range (integer and number keys), how it is set, what it is.
// sqposed.conf documents each, in this order.
constexpr ConfigKey kKeys[] = {
    {"can", "interface", 0, 0, set_can_interface, "the SocketCAN interface"},
    {"can", "base_id", 0, 0x7FF, set_can_base_id, "the first of the 16 identifiers"},
    {"depth", "source", 0, 0, set_depth_source, "kinect, replay (a fakenect recording) or sim"},
    {"depth", "kinect_serial", 0, 0, [](Key, Value v, Config& c) { return set_text(v, c.kinect_serial); },
     "the Kinect's serial; empty: the first found"},
    {"depth", "replay_dir", 0, 0, [](Key, Value v, Config& c) { return set_text(v, c.replay_dir); },
     "the recording a replay source reads"},
    {"depth", "replay_loop", 0, 0, [](Key, Value v, Config& c) { return set_bool(v, c.replay_loop); },
     "the replay starts again at its end"},
    {"depth", "frame_timeout_ms", 50, 60000,
     [](Key k, Value v, Config& c) { return set_int(k, v, c.frame_timeout_ms); },
     "no depth frame for this long: depth sensor fault"},
    {"depth", "max_lost_packets", 0, 100000,
     [](Key k, Value v, Config& c) { return set_int(k, v, c.max_lost_packets); },
     "a frame with more lost transport packets is not analysed"},
    {"depth", "near_limit_m", 0, 5, [](Key k, Value v, Config& c) { return set_number(k, v, c.near_limit_m); },
     "the nearest depth the sensor reads"},
    {"camera", "device", 0, 0,
     [](Key, Value v, Config& c) { return set_text(v == "none" ? Value() : v, c.camera_device); },
     "the colour camera's V4L2 node; none: no camera"},
    {"camera", "width", 16, 4096, [](Key k, Value v, Config& c) { return set_int(k, v, c.camera_width); },
     "the requested image width"},
    {"camera", "height", 16, 4096, [](Key k, Value v, Config& c) { return set_int(k, v, c.camera_height); },
     "the requested image height"},
    {"camera", "format", 0, 0,
     [](Key, Value v, Config& c) { return set_either(v, "yuyv", "grey", false, c.camera_grey); },
     "the requested pixel format"},
    {"camera", "frame_timeout_ms", 50, 60000,
     [](Key k, Value v, Config& c) { return set_int(k, v, c.camera_frame_timeout_ms); },
     "no camera frame for this long: camera fault"},
    {"camera", "retry_max_ms", 100, 600000,
     [](Key k, Value v, Config& c) { return set_int(k, v, c.camera_retry_max_ms); },
     "the longest wait between reopen attempts"},
    {"gpio", "estop_line", 0, 0, [](Key, Value v, Config& c) { return set_text(v, c.estop_line); },
     "the e-stop input's line name; empty: none"},
    {"gpio", "led_line", 0, 0, [](Key, Value v, Config& c) { return set_text(v, c.led_line); },
     "the status LED's line name; empty: none"},
    {"intrinsics", "source", 0, 0,
     [](Key, Value v, Config& c) { return set_either(v, "device", "manual", true, c.intrinsics_from_device); },
     "device (the depth source's calibration) or manual"},
    {"intrinsics", "fx", 10, 100000, [](Key k, Value v, Config& c) { return set_number(k, v, c.intrinsics.fx); },
     "manual focal length x (px)"},
    {"intrinsics", "fy", 10, 100000, [](Key k, Value v, Config& c) { return set_number(k, v, c.intrinsics.fy); },
     "manual focal length y (px)"},
    {"intrinsics", "cx", -10000, 10000, [](Key k, Value v, Config& c) { return set_number(k, v, c.intrinsics.cx); },
     "manual principal point x (px)"},
    {"intrinsics", "cy", -10000, 10000, [](Key k, Value v, Config& c) { return set_number(k, v, c.intrinsics.cy); },
     "manual principal point y (px)"},
    {"extrinsics", "translation_m", 0, 0, set_translation, "base_T_camera's translation (m)"},
    {"extrinsics", "rpy_deg", 0, 0, set_rotation, "base_T_camera's rotation, roll pitch yaw (deg)"},
    {"scene", "min_depth_m", 0.1, 20, [](Key k, Value v, Config& c) { return set_number(k, v, c.scene.min_depth); },
     "points nearer are ignored"},
    {"scene", "max_depth_m", 0.1, 20, [](Key k, Value v, Config& c) { return set_number(k, v, c.scene.max_depth); },
     "points farther are ignored"},
    {"scene", "max_object_extent_m", 0.01, 2,
     [](Key k, Value v, Config& c) { return set_number(k, v, c.scene.max_object_extent); },
     "larger clusters are not objects"},
    {"scene", "up", 0, 0,
     [](Key, Value v, Config& c) { return set_either(v, "camera", "base", false, c.up_from_base); },
     "where the support plane's up comes from"},
    {"scene", "max_tilt_deg", 1, 90, [](Key k, Value v, Config& c) { return set_number(k, v, c.scene.max_tilt_deg); },
     "the support plane's largest tilt from up"},
    {"scene", "support_prior", 0, 0, [](Key, Value v, Config& c) { return set_bool(v, c.scene.use_support_prior); },
     "the support-plane prior in each object's fit"},
    {"scene", "min_cluster_points", 10, kClusterPointsMax,
     [](Key k, Value v, Config& c) { return set_count(k, v, c.scene.min_cluster_points); },
     "smaller clusters are not objects"},
    {"scene", "max_cluster_points", 10, kClusterPointsMax,
     [](Key k, Value v, Config& c) { return set_count(k, v, c.scene.max_cluster_points); },
     "larger clusters are not objects"},
    {"timeouts", "status_period_ms", 10, 1000,
     [](Key k, Value v, Config& c) { return set_int(k, v, c.status_period_ms); }, "the cyclic status period"},
    {"timeouts", "controller_lost_ms", 50, 10000,
     [](Key k, Value v, Config& c) { return set_int(k, v, c.controller_lost_ms); },
     "no AC_Alive for this long: controller lost"},
    {"timeouts", "result_timeout_ms", 10, 65535,
     [](Key k, Value v, Config& c) { return set_int(k, v, c.default_result_timeout_ms); },
     "a request's deadline when it says TimeoutMs = 0"},
    {"models", "path", 0, 0, set_models_path, "the learned models' file"},
    {"models", "slots", 1, kMaxModelSlots, [](Key k, Value v, Config& c) { return set_int(k, v, c.model_slots); },
     "how many LEARN slots"},
};

const ConfigKey* find_key(std::string_view section, std::string_view key) {
  for (const ConfigKey& k : kKeys) {
    if (k.section == section && k.key == key) return &k;
  }
  return nullptr;
}

bool known_section(std::string_view section) {
  return std::any_of(std::begin(kKeys), std::end(kKeys), [&](const ConfigKey& k) { return k.section == section; });
}

int on_key(void* user, const char* section_c, const char* key_c, const char* value_c, int lineno) {
  auto& st = *static_cast<ParseState*>(user);
  st.line = lineno;
  if (!key_c) return 1;  // a section header
  const std::string_view section(section_c), key(key_c), value(value_c);
  std::string why;
  if (section.empty()) {
    why = "a key before any [section]";
  } else if (const ConfigKey* k = find_key(section, key)) {
    why = k->set(*k, value, st.config);
  } else {
    why = known_section(section) ? "unknown key" : "unknown section";
  }
  if (!why.empty() && st.error.empty()) {  // only the first error is reported; parsing goes on
    st.error = std::string("[").append(section).append("] ").append(key).append(": ").append(why);
    st.error_line = lineno;
  }
  return 1;
}

std::string located(const std::string& name, int line, const std::string& what) {
  return name + ":" + std::to_string(line) + ": " + what;
}

/// A refusal whose whole text is `text` (the error's context; no separate detail).
Unexpected<Error> refused(Errc code, const std::string& text) { return unexpected(code, text, ""); }

Result<Config> finish(ParseState& st, int rc, const std::string& name) {
  if (rc < 0) return refused(Errc::not_found, name + ": cannot read the file");
  if (rc > 0 && (st.error.empty() || rc < st.error_line)) {
    return refused(Errc::invalid_argument, located(name, rc, "malformed line (expected [section] or key = value)"));
  }
  if (!st.error.empty()) return refused(Errc::invalid_argument, located(name, st.error_line, st.error));
  if (const Status s = validate(st.config); !s.ok()) {
    return refused(Errc::invalid_argument, name + ": " + std::string(s.context().view()));
  }
  return st.config;
}

}  // namespace

std::span<const ConfigKey> config_keys() noexcept { return kKeys; }

Result<Config> load_config(const std::string& path) {
  std::ifstream in(path, std::ios::binary);
  if (!in) return refused(Errc::not_found, path + ": cannot open the configuration file");
  // Only a regular file of bounded size: /dev/zero, a FIFO or a huge file must not make
  // the daemon read (and hold) without end.
  std::error_code ec;
  const auto status = std::filesystem::status(path, ec);
  if (ec || !std::filesystem::is_regular_file(status)) {
    return refused(Errc::invalid_argument, path + ": not a regular file");
  }
  const auto size = std::filesystem::file_size(path, ec);
  if (ec || size > kMaxConfigBytes) {
    return refused(Errc::invalid_argument,
                   path + ": larger than " + std::to_string(kMaxConfigBytes) + " bytes: not a configuration file");
  }
  std::stringstream ss;
  ss << in.rdbuf();
  return parse_config(ss.str(), path);
}

Result<Config> parse_config(const std::string& text, const std::string& name) {
  // A line-by-line reader for inih, so the handler knows the line it is called for (the
  // Debian build of inih passes no line numbers to handlers).
  struct Reader {
    const std::string* text;
    std::size_t at = 0;
    ParseState* st;
  };
  ParseState st;
  Reader r{&text, 0, &st};
  const int rc = ini_parse_stream(
      [](char* out, int size, void* stream) -> char* {
        auto& rd = *static_cast<Reader*>(stream);
        if (rd.at >= rd.text->size() || size < 2) return nullptr;
        std::size_t end = rd.text->find('\n', rd.at);
        end = end == std::string::npos ? rd.text->size() : end + 1;
        const std::size_t n = std::min(end - rd.at, static_cast<std::size_t>(size - 1));
        rd.text->copy(out, n, rd.at);
        out[n] = '\0';
        rd.at += n;
        ++rd.st->line;
        return out;
      },
      &r,
      [](void* u, const char* s, const char* k, const char* v) {
        auto* p = static_cast<ParseState*>(u);
        return on_key(u, s, k, v, p->line);
      },
      &st);
  return finish(st, rc, name);
}

Status validate(const Config& c) {
  if (!c.ids.validate().ok()) return refused(Errc::invalid_argument, c.ids.validate().detail());
  if (c.depth == DepthKind::replay && c.replay_dir.empty()) {
    return refused(Errc::invalid_argument, "[depth] source = replay needs replay_dir");
  }
  if (c.controller_lost_ms < 2 * protocol::kAlivePeriodMs) {
    return refused(Errc::invalid_argument,
                   "[timeouts] controller_lost_ms must be at least two AC_Alive periods (200 ms)");
  }
  if (c.frame_timeout_ms < 2 * 34) {
    return refused(Errc::invalid_argument, "[depth] frame_timeout_ms must be at least two frame periods (68 ms)");
  }
  if (c.scene.min_cluster_points >= c.scene.max_cluster_points) {
    return refused(Errc::invalid_argument, "[scene] min_cluster_points must be below max_cluster_points");
  }
  if (c.scene.min_depth >= c.scene.max_depth) {
    return refused(Errc::invalid_argument, "[scene] min_depth_m must be below max_depth_m");
  }
  if (!c.intrinsics_from_device && !scene::validate(c.intrinsics, 640, 480).ok()) {
    return refused(Errc::invalid_argument, "[intrinsics] fx, fy, cx, cy are absurd for a 640x480 depth image");
  }
  if (const Status s = scene::validate(c.scene); !s.ok()) {
    return refused(s.code(), std::string("[scene] ") + s.detail());
  }
  return {};
}

scene::SceneOptions scene_options(const Config& c) {
  scene::SceneOptions o = c.scene;
  // A camera point p is base_R_camera p in the base frame, so the base's z seen from the
  // camera is base_R_camera^T e_z: the matrix's third row (a unit vector: R is a rotation).
  if (c.up_from_base) o.up_hint = c.base_R_camera.row(2).transpose();
  return o;
}

std::string describe(const Config& c) {
  std::ostringstream o;
  const char* depth = c.depth == DepthKind::kinect ? "kinect" : c.depth == DepthKind::replay ? "replay" : "sim";
  char base[16];
  std::snprintf(base, sizeof base, "0x%03X", c.ids.base);
  Vec3d rpy = protocol::rpy_from_matrix(c.base_R_camera) * (180.0 / std::numbers::pi);
  for (int k = 0; k < 3; ++k) rpy[k] = std::abs(rpy[k]) < 1e-9 ? 0.0 : rpy[k];  // no "-0"
  o << "can.interface = " << c.can_interface << "\n"
    << "can.base_id = " << base << " (PM receives " << base << "..+7, sends +8..+C)\n"
    << "depth.source = " << depth << "\n";
  if (c.depth == DepthKind::kinect) o << "depth.kinect_serial = " << (c.kinect_serial.empty() ? "(first found)" : c.kinect_serial) << "\n";
  if (c.depth == DepthKind::replay) o << "depth.replay_dir = " << c.replay_dir << (c.replay_loop ? " (loop)" : "") << "\n";
  o << "depth.frame_timeout_ms = " << c.frame_timeout_ms << "\n"
    << "depth.max_lost_packets = " << c.max_lost_packets << "\n"
    << "depth.near_limit_m = " << c.near_limit_m << "\n"
    << "camera.device = " << (c.camera_device.empty() ? "none" : c.camera_device) << "\n";
  if (!c.camera_device.empty()) {
    o << "camera.format = " << c.camera_width << "x" << c.camera_height << " " << (c.camera_grey ? "grey" : "yuyv")
      << ", frame timeout " << c.camera_frame_timeout_ms << " ms, retry 100.." << c.camera_retry_max_ms << " ms\n";
  }
  o << "gpio.estop_line = " << (c.estop_line.empty() ? "none" : c.estop_line) << "\n"
    << "gpio.led_line = " << (c.led_line.empty() ? "none" : c.led_line) << "\n";
  if (c.intrinsics_from_device) {
    o << "intrinsics = from the depth source's calibration\n";
  } else {
    o << "intrinsics = fx " << c.intrinsics.fx << " fy " << c.intrinsics.fy << " cx " << c.intrinsics.cx
      << " cy " << c.intrinsics.cy << "\n";
  }
  o << "extrinsics.translation_m = " << c.base_t_camera.x() << " " << c.base_t_camera.y() << " "
    << c.base_t_camera.z() << "\n"
    << "extrinsics.rpy_deg = " << rpy.x() << " " << rpy.y() << " " << rpy.z() << "\n"
    << "scene.depth_m = " << c.scene.min_depth << " .. " << c.scene.max_depth << "\n"
    << "scene.support_prior = " << (c.scene.use_support_prior ? "true" : "false") << "\n"
    << "scene.up = " << (c.up_from_base ? "base (the extrinsics' z)" : "camera (-y)") << ", max_tilt_deg "
    << c.scene.max_tilt_deg << "\n"
    << "scene.cluster_points = " << c.scene.min_cluster_points << " .. " << c.scene.max_cluster_points << "\n"
    << "timeouts: status " << c.status_period_ms << " ms, controller lost " << c.controller_lost_ms
    << " ms, result " << c.default_result_timeout_ms << " ms\n"
    << "models.path = " << c.models_path << " (" << c.model_slots << " slots)\n";
  return o.str();
}

}  // namespace sqpose::app
