// SPDX-License-Identifier: BSD-3-Clause
// sqpose-usbip-kinect: the emulated Kinect camera (usbip_kinect.hpp) as a program, for the
// daemon end-to-end scenario: attaches to vhci_hcd.0 and streams the rendered scene until
// the port is detached or SIGTERM.
//   sqpose-usbip-kinect DEPTH_M.f32 [--port N] [--loss-every N] [--fps F]   (F: 1..29)
#include <signal.h>

#include <cstdio>
#include <cstdlib>
#include <cstring>
#include <string>
#include <thread>

#include "../common_encode.hpp"
#include "sqpose/hal/depth_convert.hpp"
#include "usbip_kinect.hpp"

namespace {
sqpose::systest::UsbipKinect* g_emu = nullptr;
void on_term(int) {
  if (g_emu) g_emu->stop();
}
}  // namespace

int main(int argc, char** argv) {
  using namespace sqpose;
  if (argc < 2) {
    std::fprintf(stderr, "usage: sqpose-usbip-kinect DEPTH_M.f32 [--port N] [--loss-every N] [--fps F]\n");
    return 2;
  }
  systest::UsbipKinect::Options o;
  std::uint32_t loss_every = 0;
  for (int i = 2; i + 1 < argc; i += 2) {
    if (!std::strcmp(argv[i], "--port")) o.vhci_port = std::atoi(argv[i + 1]);
    else if (!std::strcmp(argv[i], "--loss-every")) loss_every = static_cast<std::uint32_t>(std::atoi(argv[i + 1]));
    else if (!std::strcmp(argv[i], "--fps") && std::atoi(argv[i + 1]) > 0)
      o.frame_slots = static_cast<unsigned>(8000 / std::atoi(argv[i + 1]));
  }
  std::vector<float> z(hal::capacity::kDepthPixels);
  std::FILE* f = std::fopen(argv[1], "rb");
  if (!f || std::fread(z.data(), sizeof(float), z.size(), f) != z.size()) {
    std::fprintf(stderr, "sqpose-usbip-kinect: cannot read %s\n", argv[1]);
    return 1;
  }
  std::fclose(f);
  auto cal = hal::kinect::device_calibration(o.zero_plane);
  if (!cal) return 1;
  systest::UsbipKinect emu(o);
  emu.set_frames({systest::encode_depth(z, *cal)});
  if (loss_every) emu.set_loss(loss_every, 100);
  g_emu = &emu;
  struct sigaction sa {};
  sa.sa_handler = on_term;
  sigaction(SIGTERM, &sa, nullptr);
  sigaction(SIGINT, &sa, nullptr);
  const std::string err = emu.attach();
  if (!err.empty()) {
    std::fprintf(stderr, "sqpose-usbip-kinect: %s\n", err.c_str());
    return 1;
  }
  std::printf("sqpose-usbip-kinect: attached to vhci port %d\n", o.vhci_port);
  std::fflush(stdout);
  emu.serve();
  const auto s = emu.stats();
  std::printf("sqpose-usbip-kinect: done: %llu control, %llu iso URBs, %llu frames, %llu packets, %llu dropped\n",
              static_cast<unsigned long long>(s.control), static_cast<unsigned long long>(s.iso_urbs),
              static_cast<unsigned long long>(s.frames), static_cast<unsigned long long>(s.packets),
              static_cast<unsigned long long>(s.packets_dropped));
  return 0;
}
