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

int on_key(void* user, const char* section_c, const char* key_c, const char* value_c, int lineno) {
  auto& st = *static_cast<ParseState*>(user);
  st.line = lineno;
  if (!key_c) return 1;  // a section header
  const std::string_view section(section_c), key(key_c), value(value_c);
  Config& c = st.config;
  std::string why;
  long long i = 0;
  double d = 0;
  bool b = false;
  Vec3d v3;
  // 'value' opening a message (appended: g++ 12 warns falsely on "'" + std::string, -Wrestrict)
  auto quoted = [](std::string_view v) { return std::string("'").append(v); };
  auto fail = [&](const std::string& w) {
    if (st.error.empty()) {
      st.error = std::string("[").append(section).append("] ").append(key).append(": ").append(w);
      st.error_line = lineno;
    }
    return 1;  // keep going; only the first error is reported
  };
  auto int_in = [&](long long lo, long long hi, int& dst) {
    if (!parse_int(value, lo, hi, i)) {
      return fail(quoted(value) + "' is not an integer in " + std::to_string(lo) + ".." + std::to_string(hi));
    }
    dst = static_cast<int>(i);
    return 1;
  };
  auto dbl_in = [&](double lo, double hi, double& dst) {
    if (!parse_double(value, d) || d < lo || d > hi) {
      char b2[96];
      std::snprintf(b2, sizeof b2, "' is not a number in [%g, %g]", lo, hi);
      return fail(quoted(value) + b2);
    }
    dst = d;
    return 1;
  };
  if (section.empty()) {
    return fail("a key before any [section]");
  }
  if (section == "can") {
    if (key == "interface") {
      if (value.empty() || value.size() > 15) return fail("an interface name of 1..15 characters");
      c.can_interface = value;
      return 1;
    }
    if (key == "base_id") {
      if (!parse_int(value, 0, 0x7FF, i)) return fail(quoted(value) + "' is not an 11-bit identifier");
      c.ids.base = static_cast<std::uint16_t>(i);
      if (!c.ids.validate().ok()) return fail(c.ids.validate().detail());
      return 1;
    }
  } else if (section == "depth") {
    if (key == "source") {
      if (value == "kinect") c.depth = DepthKind::kinect;
      else if (value == "replay") c.depth = DepthKind::replay;
      else if (value == "sim") c.depth = DepthKind::sim;
      else return fail(quoted(value) + "' is not one of kinect, replay, sim");
      return 1;
    }
    if (key == "kinect_serial") return c.kinect_serial = value, 1;
    if (key == "replay_dir") return c.replay_dir = value, 1;
    if (key == "replay_loop") {
      if (!parse_bool(value, b)) return fail(quoted(value) + "' is not true or false");
      c.replay_loop = b;
      return 1;
    }
    if (key == "frame_timeout_ms") return int_in(50, 60000, c.frame_timeout_ms);
    if (key == "max_lost_packets") return int_in(0, 100000, c.max_lost_packets);
    if (key == "near_limit_m") return dbl_in(0, 5, c.near_limit_m);
  } else if (section == "camera") {
    if (key == "device") return c.camera_device = (value == "none" ? "" : std::string(value)), 1;
    if (key == "width") return int_in(16, 4096, c.camera_width);
    if (key == "height") return int_in(16, 4096, c.camera_height);
    if (key == "format") {
      if (value == "yuyv") c.camera_grey = false;
      else if (value == "grey") c.camera_grey = true;
      else return fail(quoted(value) + "' is not yuyv or grey");
      return 1;
    }
    if (key == "frame_timeout_ms") return int_in(50, 60000, c.camera_frame_timeout_ms);
    if (key == "retry_max_ms") return int_in(100, 600000, c.camera_retry_max_ms);
  } else if (section == "gpio") {
    if (key == "estop_line") return c.estop_line = value, 1;
    if (key == "led_line") return c.led_line = value, 1;
  } else if (section == "intrinsics") {
    if (key == "source") {
      if (value == "device") c.intrinsics_from_device = true;
      else if (value == "manual") c.intrinsics_from_device = false;
      else return fail(quoted(value) + "' is not device or manual");
      return 1;
    }
    if (key == "fx") return dbl_in(10, 100000, c.intrinsics.fx);
    if (key == "fy") return dbl_in(10, 100000, c.intrinsics.fy);
    if (key == "cx") return dbl_in(-10000, 10000, c.intrinsics.cx);
    if (key == "cy") return dbl_in(-10000, 10000, c.intrinsics.cy);
  } else if (section == "extrinsics") {
    if (key == "translation_m") {
      if (!parse_vec3(value, v3) || v3.cwiseAbs().maxCoeff() > 10.0) return fail("three numbers (metres, |x| <= 10)");
      c.base_t_camera = v3;
      return 1;
    }
    if (key == "rpy_deg") {
      if (!parse_vec3(value, v3) || v3.cwiseAbs().maxCoeff() > 360.0) return fail("three angles in degrees (roll pitch yaw)");
      c.base_R_camera = protocol::matrix_from_rpy(v3 * (std::numbers::pi / 180.0));
      return 1;
    }
  } else if (section == "scene") {
    if (key == "min_depth_m") return dbl_in(0.1, 20, c.scene.min_depth);
    if (key == "max_depth_m") return dbl_in(0.1, 20, c.scene.max_depth);
    if (key == "max_object_extent_m") return dbl_in(0.01, 2, c.scene.max_object_extent);
    if (key == "up") {
      if (value == "camera") c.up_from_base = false;
      else if (value == "base") c.up_from_base = true;
      else return fail(quoted(value) + "' is not camera or base");
      return 1;
    }
    if (key == "max_tilt_deg") return dbl_in(1, 90, c.scene.max_tilt_deg);
    if (key == "support_prior") {
      if (!parse_bool(value, b)) return fail(quoted(value) + "' is not true or false");
      c.scene.use_support_prior = b;
      return 1;
    }
    if (key == "min_cluster_points") {
      int n = 0;
      int_in(10, static_cast<long long>(capacity::kMaxClusterPoints), n);
      c.scene.min_cluster_points = static_cast<std::size_t>(n);
      return 1;
    }
    if (key == "max_cluster_points") {
      int n = 0;
      int_in(10, static_cast<long long>(capacity::kMaxClusterPoints), n);
      c.scene.max_cluster_points = static_cast<std::size_t>(n);
      return 1;
    }
  } else if (section == "timeouts") {
    if (key == "status_period_ms") return int_in(10, 1000, c.status_period_ms);
    if (key == "controller_lost_ms") return int_in(50, 10000, c.controller_lost_ms);
    if (key == "result_timeout_ms") return int_in(10, 65535, c.default_result_timeout_ms);
  } else if (section == "models") {
    if (key == "path") {
      if (value.empty()) return fail("a file path");
      c.models_path = value;
      return 1;
    }
    if (key == "slots") return int_in(1, kMaxModelSlots, c.model_slots);
  } else {
    return fail("unknown section");
  }
  return fail("unknown key");
}

std::string located(const std::string& name, int line, const std::string& what) {
  return name + ":" + std::to_string(line) + ": " + what;
}

Result<Config> finish(ParseState& st, int rc, const std::string& name, std::string& error) {
  if (rc < 0) {
    error = name + ": cannot read the file";
    return unexpected(Errc::not_found, "cannot read the configuration file");
  }
  if (rc > 0 && (st.error.empty() || rc < st.error_line)) {
    error = located(name, rc, "malformed line (expected [section] or key = value)");
    return unexpected(Errc::invalid_argument, "malformed configuration");
  }
  if (!st.error.empty()) {
    error = located(name, st.error_line, st.error);
    return unexpected(Errc::invalid_argument, "bad configuration value");
  }
  if (!validate(st.config, error).ok()) {
    error = name + ": " + error;
    return unexpected(Errc::invalid_argument, "inconsistent configuration");
  }
  return st.config;
}

}  // namespace

Result<Config> load_config(const std::string& path, std::string& error) {
  std::ifstream in(path, std::ios::binary);
  if (!in) {
    error = path + ": cannot open the configuration file";
    return unexpected(Errc::not_found, "cannot open the configuration file");
  }
  // Only a regular file of bounded size: /dev/zero, a FIFO or a huge file must not make
  // the daemon read (and hold) without end.
  std::error_code ec;
  const auto status = std::filesystem::status(path, ec);
  if (ec || !std::filesystem::is_regular_file(status)) {
    error = path + ": not a regular file";
    return unexpected(Errc::invalid_argument, "the configuration is not a regular file");
  }
  const auto size = std::filesystem::file_size(path, ec);
  if (ec || size > kMaxConfigBytes) {
    error = path + ": larger than " + std::to_string(kMaxConfigBytes) + " bytes: not a configuration file";
    return unexpected(Errc::invalid_argument, "configuration file too large");
  }
  std::stringstream ss;
  ss << in.rdbuf();
  return parse_config(ss.str(), path, error);
}

Result<Config> parse_config(const std::string& text, const std::string& name, std::string& error) {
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
  return finish(st, rc, name, error);
}

Status validate(const Config& c, std::string& error) {
  if (!c.ids.validate().ok()) {
    error = c.ids.validate().detail();
    return Status(Errc::invalid_argument, "bad base id");
  }
  if (c.depth == DepthKind::replay && c.replay_dir.empty()) {
    error = "[depth] source = replay needs replay_dir";
    return Status(Errc::invalid_argument, "replay without a directory");
  }
  if (c.controller_lost_ms < 2 * protocol::kAlivePeriodMs) {
    error = "[timeouts] controller_lost_ms must be at least two AC_Alive periods (200 ms)";
    return Status(Errc::invalid_argument, "controller timeout too short");
  }
  if (c.frame_timeout_ms < 2 * 34) {
    error = "[depth] frame_timeout_ms must be at least two frame periods (68 ms)";
    return Status(Errc::invalid_argument, "frame timeout too short");
  }
  if (c.scene.min_cluster_points >= c.scene.max_cluster_points) {
    error = "[scene] min_cluster_points must be below max_cluster_points";
    return Status(Errc::invalid_argument, "cluster limits");
  }
  if (c.scene.min_depth >= c.scene.max_depth) {
    error = "[scene] min_depth_m must be below max_depth_m";
    return Status(Errc::invalid_argument, "depth limits");
  }
  if (!c.intrinsics_from_device && !scene::validate(c.intrinsics, 640, 480).ok()) {
    error = "[intrinsics] fx, fy, cx, cy are absurd for a 640x480 depth image";
    return Status(Errc::invalid_argument, "intrinsics");
  }
  if (const Status s = scene::validate(c.scene); !s.ok()) {
    error = std::string("[scene] ") + s.detail();
    return s;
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
