// SPDX-License-Identifier: BSD-3-Clause
// sqposed's configuration parser (firmware_app/src/config.cpp, through parse_config, which
// takes the text). Invariants: an error is one line that names the file (and a line
// number for a bad line); an accepted configuration passes validate(), keeps every value
// in its documented domain (sqposed.conf), has a rotation for its extrinsics, is finite,
// and parsing is deterministic (the same text gives the same description).
#include <cmath>
#include <cstdint>
#include <string>

#include <Eigen/LU>

#include "fuzz_check.hpp"
#include "sqpose/app/config.hpp"
#include "sqpose/core/capacity.hpp"

extern "C" int LLVMFuzzerTestOneInput(const std::uint8_t* data, std::size_t size) {
  using namespace sqpose;
  const std::string text(reinterpret_cast<const char*>(data), size);
  auto c = app::parse_config(text, "fuzz.conf");
  if (!c) {
    const std::string_view error = c.error().context.view();
    FUZZ_CHECK(!error.empty());
    FUZZ_CHECK(error.rfind("fuzz.conf:", 0) == 0);
    FUZZ_CHECK(error.find('\n') == std::string::npos);
    return 0;
  }
  FUZZ_CHECK(app::validate(*c).ok());
  FUZZ_CHECK(c->ids.validate().ok());
  FUZZ_CHECK(!c->can_interface.empty() && c->can_interface.size() <= 15);
  FUZZ_CHECK(c->frame_timeout_ms >= 68 && c->frame_timeout_ms <= 60000);
  FUZZ_CHECK(c->status_period_ms >= 10 && c->status_period_ms <= 1000);
  FUZZ_CHECK(c->controller_lost_ms >= 200 && c->controller_lost_ms <= 10000);
  FUZZ_CHECK(c->default_result_timeout_ms >= 10 && c->default_result_timeout_ms <= 65535);
  FUZZ_CHECK(c->model_slots >= 1 && c->model_slots <= app::kMaxModelSlots);
  FUZZ_CHECK(!c->models_path.empty());
  FUZZ_CHECK(c->scene.min_cluster_points >= 10 &&
             c->scene.min_cluster_points < c->scene.max_cluster_points &&
             c->scene.max_cluster_points <= capacity::kMaxClusterPoints);
  FUZZ_CHECK(std::isfinite(c->scene.min_depth) && c->scene.min_depth < c->scene.max_depth);
  FUZZ_CHECK(c->base_t_camera.allFinite() && c->base_t_camera.cwiseAbs().maxCoeff() <= 10.0);
  FUZZ_CHECK(c->base_R_camera.allFinite());
  FUZZ_CHECK(std::abs(c->base_R_camera.determinant() - 1.0) < 1e-9);
  FUZZ_CHECK((c->base_R_camera.transpose() * c->base_R_camera - Mat3d::Identity()).cwiseAbs().maxCoeff() < 1e-9);
  if (!c->intrinsics_from_device) {
    FUZZ_CHECK(std::isfinite(c->intrinsics.fx) && c->intrinsics.fx > 0);
    FUZZ_CHECK(std::isfinite(c->intrinsics.fy) && c->intrinsics.fy > 0);
  }
  const std::string d = app::describe(*c);
  FUZZ_CHECK(!d.empty());
  auto again = app::parse_config(text, "fuzz.conf");
  FUZZ_CHECK(again.has_value() && app::describe(*again) == d);
  return 0;
}
