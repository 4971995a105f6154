// SPDX-License-Identifier: BSD-3-Clause
// Writes what the guest of the system tests plays and what the host checks against:
//   OUT/replay/INDEX.txt, d-*.pgm   the simulated board's demo scene, rendered (seed 7) and
//                                   encoded with the Kinect fallback table, as a fakenect
//                                   recording (3 frames at 30 Hz, looped by the daemon)
//   OUT/depth_m.f32                 the same rendered frame in metres (640x480 float LE),
//                                   which the emulated Kinect encodes with its own table
//   OUT/truth.txt                   one line per object: cx cy cz a1 a2 a3 (camera frame, m)
//   OUT/replay.conf, kinect.conf    sqposed configurations for the guest (vcan0, the
//                                   renderer's intrinsics; kinect.conf adds gpio-sim's lines)
// usage: sqpose_system_scene OUT
#include <sys/stat.h>

#include <cstdio>
#include <string>

#include "sqpose/sim/sim_board.hpp"
#include "sqpose/hal/depth_convert.hpp"
#include "../common_encode.hpp"

namespace {

bool write_file(const std::string& path, const void* data, std::size_t n) {
  std::FILE* f = std::fopen(path.c_str(), "wb");
  if (!f) return false;
  const bool ok = std::fwrite(data, 1, n, f) == n;
  return std::fclose(f) == 0 && ok;
}

std::string config(const sqpose::synth::KinectModel& cam, bool kinect) {
  char buf[2048];
  std::snprintf(buf, sizeof buf,
                "# Written by sqpose_system_scene for the system-test guest (tests/system).\n"
                "[can]\ninterface = vcan0\nbase_id = 0x680\n"
                "[depth]\nsource = %s\n%s"
                // Under TCG a Debug build analyses a frame in about a second: give the
                // depth and controller watchdogs room (behaviour, not timing, is tested).
                "frame_timeout_ms = 10000\n"
                "[gpio]\nestop_line = %s\nled_line = %s\n"
                "[intrinsics]\nsource = manual\nfx = %.4f\nfy = %.4f\ncx = %.4f\ncy = %.4f\n"
                "[timeouts]\ncontroller_lost_ms = 5000\nresult_timeout_ms = 20000\n"
                "[models]\npath = /tmp/sqpose-models.txt\n",
                kinect ? "kinect" : "replay", kinect ? "" : "replay_dir = /data/replay\nreplay_loop = true\n",
                kinect ? "SQ_ESTOP" : "", kinect ? "SQ_STATUS_LED" : "", cam.fx, cam.fy, cam.cx, cam.cy);
  return buf;
}

}  // namespace

int main(int argc, char** argv) {
  using namespace sqpose;
  if (argc != 2) {
    std::fprintf(stderr, "usage: sqpose_system_scene OUT\n");
    return 2;
  }
  const std::string out = argv[1];
  ::mkdir(out.c_str(), 0755);
  ::mkdir((out + "/replay").c_str(), 0755);
  const synth::Scene scene = app::sim::demo_scene();
  const synth::KinectModel cam = app::sim::sim_camera();
  const synth::DepthFrame f = synth::render(scene, cam, 7);
  if (!write_file(out + "/depth_m.f32", f.depth.data(), f.depth.size() * sizeof(float))) return 1;
  const std::vector<std::uint16_t> raw = systest::encode_depth(f.depth, hal::kinect::fallback_calibration());
  std::string index;
  for (int k = 0; k < 3; ++k) {
    char name[96];
    std::snprintf(name, sizeof name, "d-%.6f-%u.pgm", 1000.0 + k / 30.0,
                  1000u + static_cast<unsigned>(k) * hal::kinect::kDepthFramePeriodTicks);
    std::string pgm = "P5 640 480 65535\n";
    pgm.append(reinterpret_cast<const char*>(raw.data()), raw.size() * 2);  // little-endian, as fakenect
    if (!write_file(out + "/replay/" + name, pgm.data(), pgm.size())) return 1;
    index += std::string(name) + "\n";
  }
  if (!write_file(out + "/replay/INDEX.txt", index.data(), index.size())) return 1;
  std::string truth;
  for (const Superquadric& s : scene.objects) {
    char line[160];
    std::snprintf(line, sizeof line, "%.6f %.6f %.6f %.6f %.6f %.6f\n", s.t.x(), s.t.y(), s.t.z(), s.a.x(), s.a.y(),
                  s.a.z());
    truth += line;
  }
  if (!write_file(out + "/truth.txt", truth.data(), truth.size())) return 1;
  for (bool k : {false, true}) {
    const std::string c = config(cam, k);
    if (!write_file(out + (k ? "/kinect.conf" : "/replay.conf"), c.data(), c.size())) return 1;
  }
  std::printf("sqpose_system_scene: %zu objects, %zu valid pixels -> %s\n", scene.objects.size(),
              static_cast<std::size_t>(std::count_if(f.depth.begin(), f.depth.end(), [](float z) { return z > 0; })),
              out.c_str());
  return 0;
}
