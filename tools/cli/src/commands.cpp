// SPDX-License-Identifier: BSD-3-Clause
// `sqpose fit | scene | demo | synth | version | help`.
#include "commands.hpp"

#include <charconv>
#include <chrono>
#include <cmath>
#include <memory>
#include <ostream>
#include <string>
#include <string_view>
#include <vector>

#include "json.hpp"
#include "scene_command.hpp"
#include "sqpose/core/fit/superquadric_fit.hpp"
#include "sqpose/io/cloud_io.hpp"
#include "sqpose/synth/metrics.hpp"
#include "sqpose/synth/sample.hpp"

#ifndef SQPOSE_VERSION
#define SQPOSE_VERSION "unknown"
#endif

namespace sqpose::cli {
namespace {

using Clock = std::chrono::steady_clock;

constexpr const char* kUsage =
    "usage: sqpose fit CLOUD.{pcd,ply} [--method view|multiscale|radial|paper|classic] [--smax M] [--smin M]\n"
    "                  [--scales N] [--tau T] [--robust C] [--surface-out FILE.ply]\n"
    "                  [--time-limit-ms MS] [--plane nx,ny,nz,d]\n"
    "       sqpose scene FRAME.{pcd,png,pgm} [--intrinsics fx,fy,cx,cy] [--depth-scale N]\n"
    "                    [--png-out FILE.png]\n"
    "       sqpose demo [--method view|multiscale|radial|paper|classic] [--robust C]\n"
    "       sqpose synth OUT.{pcd,ply} [--seed N]\n"
    "       sqpose version\n";

bool parse_double(std::string_view s, double& v) {
  const auto r = std::from_chars(s.data(), s.data() + s.size(), v);
  return r.ec == std::errc() && r.ptr == s.data() + s.size() && std::isfinite(v);
}

bool parse_int(std::string_view s, long long& v) {
  const auto r = std::from_chars(s.data(), s.data() + s.size(), v);
  return r.ec == std::errc() && r.ptr == s.data() + s.size();
}

/// --flag VALUE pairs after the positional arguments.
struct Args {
  std::vector<std::string_view> positional;
  std::vector<std::pair<std::string_view, std::string_view>> flags;
};

/// A usage error: Errc::invalid_argument with the text `what` (its context).
Status usage(std::string_view what) { return Error{Errc::invalid_argument, 0, "", ErrorContext(what)}; }

Status split_args(int argc, const char* const* argv, int first, Args& a) {
  for (int i = first; i < argc; ++i) {
    const std::string_view s = argv[i];
    if (s.size() > 2 && s.substr(0, 2) == "--") {
      if (i + 1 >= argc) return usage("missing value for " + std::string(s));
      a.flags.emplace_back(s, argv[++i]);
    } else {
      a.positional.push_back(s);
    }
  }
  return {};
}

struct DeadlineContext {
  Clock::time_point end;
};

bool deadline_expired(const void* ctx) {
  return Clock::now() >= static_cast<const DeadlineContext*>(ctx)->end;
}

struct FitSettings {
  /// The default and most accurate method (view_options()): the multi-scale fit of the
  /// sized radial residual with the visual hull of the cloud's one view (the cloud in its
  /// camera's frame; the hull is off by itself otherwise).
  std::string method = "view";
  MultiscaleOptions multiscale{};
  ClassicOptions classic{};
  std::string surface_out;
  double time_limit_ms = 10000.0;
  double robust = -1.0;  ///< --robust; < 0: the method's default
};

/// Applies the fit flags; a usage error names the flag.
Status apply_fit_flags(const Args& a, FitSettings& s, bool allow_surface) {
  for (const auto& [flag, value] : a.flags) {
    double d = 0;
    long long n = 0;
    if (flag == "--method") {
      if (value != "view" && value != "multiscale" && value != "radial" && value != "classic" && value != "paper")
        return usage("--method must be view, multiscale, radial, paper or classic");
      s.method = std::string(value);
    } else if (flag == "--robust") {
      if (!parse_double(value, d) || d < 0) return usage("--robust must be a number >= 0");
      s.robust = d;
    } else if (flag == "--smax") {
      if (!parse_double(value, d) || d <= 0) return usage("--smax must be a positive number");
      s.multiscale.s_max = d;
    } else if (flag == "--smin") {
      if (!parse_double(value, d) || d <= 0) return usage("--smin must be a positive number");
      s.multiscale.s_min = d;
    } else if (flag == "--scales") {
      if (!parse_int(value, n) || n < 1 || n > static_cast<long long>(capacity::kMaxScales))
        return usage("--scales must be an integer in 1.." + std::to_string(capacity::kMaxScales));
      s.multiscale.scales = static_cast<int>(n);
    } else if (flag == "--tau") {
      if (!parse_double(value, d) || d < 0) return usage("--tau must be a number >= 0");
      s.multiscale.tau = d;
    } else if (flag == "--plane") {
      // The support plane n . p + d = 0, n towards the object (cloud units).
      double v[4];
      std::size_t k = 0, start = 0;
      for (; k < 4 && start <= value.size(); ++k) {
        const std::size_t comma = value.find(',', start);
        const std::string_view part = value.substr(start, comma == std::string_view::npos ? value.npos : comma - start);
        if (!parse_double(part, v[k])) break;
        start = comma == std::string_view::npos ? value.size() + 1 : comma + 1;
      }
      if (k != 4 || start <= value.size() || !(Vec3d(v[0], v[1], v[2]).norm() > 0.0))
        return usage("--plane must be nx,ny,nz,d with a non-zero normal");
      s.multiscale.support = {true, {Vec3d(v[0], v[1], v[2]), v[3]}, 1.0};
    } else if (flag == "--time-limit-ms") {
      if (!parse_double(value, d) || d <= 0) return usage("--time-limit-ms must be a positive number");
      s.time_limit_ms = d;
    } else if (flag == "--surface-out" && allow_surface) {
      s.surface_out = std::string(value);
    } else {
      return usage("unknown option " + std::string(flag));
    }
  }
  if (s.multiscale.s_max < s.multiscale.s_min) return usage("--smax must be >= --smin");
  return {};
}

/// Runs the chosen fit with a deadline; fills `ms` with the fit's own time.
Result<FitResult> run_fit(PointSpan cloud, FitSettings& s, FitWorkspace& ws, double& ms) {
  DeadlineContext ctx{Clock::now() + std::chrono::microseconds(static_cast<long long>(s.time_limit_ms * 1000))};
  const lm::Deadline deadline{&deadline_expired, &ctx};
  s.multiscale.lm.deadline = deadline;
  s.classic.lm.deadline = deadline;
  if (s.method == "view" || s.method == "radial") {
    // The method's own options, with what the command line sets (apply_fit_flags: the
    // voxel sizes, scales, tau, plane) and the deadline kept: nothing of the method is
    // copied by hand, so an ingredient added to view_options() reaches `sqpose fit` too.
    const MultiscaleOptions& flags = s.multiscale;
    MultiscaleOptions m = s.method == "view" ? view_options() : geometric_options();
    m.s_max = flags.s_max;
    m.s_min = flags.s_min;
    m.scales = flags.scales;
    m.tau = flags.tau;
    m.support = flags.support;
    m.lm.deadline = flags.lm.deadline;
    s.multiscale = m;
  }
  if (s.method == "paper") {
    // Duncan et al. as published: unweighted voxel centroids, least squares, the given
    // voxel sizes.
    s.multiscale.robust_scale = 0.0;
    s.multiscale.count_weights = false;
    s.multiscale.relative_s_max = 0.0;
  }
  if (s.robust >= 0.0) s.multiscale.robust_scale = s.classic.robust_scale = s.robust;
  const auto t0 = Clock::now();
  auto r = s.method == "classic" ? fit_classic(cloud, s.classic, ws) : fit_multiscale(cloud, s.multiscale, ws);
  ms = std::chrono::duration<double, std::milli>(Clock::now() - t0).count();
  return r;
}

std::string describe(const Error& e) {
  std::string m = to_string(e.code);
  if (e.detail && *e.detail) m += std::string(": ") + e.detail;
  return m;
}

int cmd_fit(const Args& a, std::ostream& out, std::ostream& err) {
  if (a.positional.size() != 1) {
    err << "sqpose fit: expected exactly one CLOUD file\n";
    return 2;
  }
  FitSettings s;
  if (const Status u = apply_fit_flags(a, s, true); !u) {
    err << "sqpose fit: " << u.message().view() << "\n";
    return 2;
  }
  const std::string path(a.positional[0]);
  auto cloud = io::read_cloud(path);
  if (!cloud) {
    err << "sqpose fit: " << message(cloud.error()).view() << "\n";
    return 1;
  }
  auto ws = std::make_unique<FitWorkspace>();
  double ms = 0;
  auto r = run_fit(cloud->points, s, *ws, ms);
  if (!r) {
    err << "sqpose fit: " << path << ": " << describe(r.error()) << "\n";
    return 1;
  }
  if (!is_finite(*r)) {
    err << "sqpose fit: " << path << ": the fit produced a non-finite number\n";
    return 1;
  }
  if (r->termination == lm::Termination::deadline) {
    err << "sqpose fit: " << path << ": time limit of " << s.time_limit_ms << " ms reached\n";
    return 1;
  }
  if (!s.surface_out.empty()) {
    std::vector<Vec3f> surface(64 * 128);
    r->superquadric.sample_surface(surface, 64, 128);
    if (const Status w = io::write_ply(s.surface_out, surface); !w) {
      err << "sqpose fit: " << w.message().view() << "\n";
      return 1;
    }
  }
  out << fit_json(*r, s.method.c_str(), ms) << "\n";
  return 0;
}

int cmd_demo(const Args& a, std::ostream& out, std::ostream& err) {
  FitSettings s;
  if (!a.positional.empty()) {
    err << "sqpose demo: takes no file\n";
    return 2;
  }
  if (const Status u = apply_fit_flags(a, s, false); !u) {
    err << "sqpose demo: " << u.message().view() << "\n";
    return 2;
  }
  const synth::ObjectSample sample = synth::demo_sample();
  auto ws = std::make_unique<FitWorkspace>();
  double ms = 0;
  auto r = run_fit(sample.points, s, *ws, ms);
  if (!r || !is_finite(*r)) {
    err << "sqpose demo: the fit failed: " << (r ? "non-finite result" : describe(r.error())) << "\n";
    return 1;
  }
  const eval::ObjectError e = eval::evaluate(r->superquadric, sample.truth);
  char errors[160];
  std::snprintf(errors, sizeof errors,
                "{\"centroid_mm\":%.3f,\"principal_axis_deg\":%.3f,\"volume_iou\":%.4f}",
                e.centroid_m * 1000.0, e.axis_deg, e.iou);
  out << "{\"sample\":\"synthetic Kinect v1 view of a can-like cylinder standing on a table, "
      << sample.points.size() << " points\",\"truth\":" << superquadric_json(sample.truth)
      << ",\"result\":" << fit_json(*r, s.method.c_str(), ms) << ",\"errors\":" << errors << "}\n";
  return 0;
}

int cmd_synth(const Args& a, std::ostream& out, std::ostream& err) {
  if (a.positional.size() != 1) {
    err << "sqpose synth: expected exactly one OUT file\n";
    return 2;
  }
  long long seed = 1;
  for (const auto& [flag, value] : a.flags) {
    if (flag == "--seed" && parse_int(value, seed) && seed >= 0) continue;
    err << "sqpose synth: bad option " << flag << " " << value << "\n";
    return 2;
  }
  const synth::ObjectSample sample = synth::make_object_sample(static_cast<std::uint64_t>(seed));
  const std::string path(a.positional[0]);
  const bool ply = path.size() >= 4 && (path.substr(path.size() - 4) == ".ply" || path.substr(path.size() - 4) == ".PLY");
  io::Cloud c;
  c.points = sample.points;
  c.width = static_cast<std::uint32_t>(c.points.size());
  const Status w = ply ? io::write_ply(path, sample.points) : io::write_pcd(path, c, "binary");
  if (!w) {
    err << "sqpose synth: " << w.message().view() << "\n";
    return 1;
  }
  out << "{\"file\":\"" << path << "\",\"points\":" << sample.points.size()
      << ",\"seed\":" << seed << ",\"lying\":" << (sample.lying ? "true" : "false")
      << ",\"truth\":" << superquadric_json(sample.truth) << "}\n";
  return 0;
}

}  // namespace

int run(int argc, const char* const* argv, std::ostream& out, std::ostream& err) {
  if (argc < 2) {
    err << kUsage;
    return 2;
  }
  const std::string_view cmd = argv[1];
  if (cmd == "version" || cmd == "--version") {
    out << "{\"sqpose\":\"" << SQPOSE_VERSION << "\"}\n";
    return 0;
  }
  if (cmd == "help" || cmd == "--help" || cmd == "-h") {
    out << kUsage;
    return 0;
  }
  Args a;
  if (const Status u = split_args(argc, argv, 2, a); !u) {
    err << "sqpose " << cmd << ": " << u.message().view() << "\n";
    return 2;
  }
  if (cmd == "fit") return cmd_fit(a, out, err);
  if (cmd == "demo") return cmd_demo(a, out, err);
  if (cmd == "synth") return cmd_synth(a, out, err);
  if (cmd == "scene") return cmd_scene(a.positional, a.flags, out, err);
  err << "sqpose: unknown command '" << cmd << "'\n" << kUsage;
  return 2;
}

}  // namespace sqpose::cli
