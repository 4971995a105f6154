// SPDX-License-Identifier: BSD-3-Clause
// The arm controller's side of a system-test run, as cansend arguments: prints one line
// per step, "<delay ms> <id>#<hex>" (send, then wait) or "0 @<name>" (the guest script
// runs its hook <name> there). Frames are encoded with the project codec (CRC, alive
// counters per identifier); can-utils' cansend puts them on vcan0, so the daemon is
// talked to by an independent program over the kernel's CAN stack.
//
//   sqpose-system-arm [--state FILE] STEP...
//     steps: alive:N (N AC_Alive at 100 ms), locate:ID:TIMEOUT_MS, track:ID:TIMEOUT_MS,
//            cancel:ID, @name
//     --state FILE keeps the alive counters across runs (read at start, written at the end),
//     so a guest script can send its plan in pieces as a real arm's stream would be.
#include <cstdio>
#include <cstdlib>
#include <cstring>
#include <string>

#include "sqpose/core/protocol/arm_protocol.hpp"

int main(int argc, char** argv) {
  using namespace sqpose::protocol;
  const MessageIds ids{};
  TxCounters tx;
  int first = 1;
  std::string state;
  unsigned sent_alive = 0, sent_request = 0;
  if (argc > 2 && std::strcmp(argv[1], "--state") == 0) {
    state = argv[2];
    first = 3;
    if (std::FILE* f = std::fopen(state.c_str(), "r")) {
      if (std::fscanf(f, "%u %u", &sent_alive, &sent_request) != 2) sent_alive = sent_request = 0;
      std::fclose(f);
    }
    for (unsigned k = 0; k < sent_alive % 16; ++k) (void)tx.next(Offset::alive);
    for (unsigned k = 0; k < sent_request % 16; ++k) (void)tx.next(Offset::request);
  }
  auto print = [](int delay, const sqpose::CanFrame& f) {
    std::printf("%d %03X#", delay, f.id);
    for (int i = 0; i < f.dlc; ++i) std::printf("%02X", f.data[static_cast<std::size_t>(i)]);
    std::printf("\n");
  };
  for (int i = first; i < argc; ++i) {
    const std::string s = argv[i];
    if (s[0] == '@') {
      std::printf("0 %s\n", s.c_str());
    } else if (s.rfind("alive:", 0) == 0) {
      const int n = std::atoi(s.c_str() + 6);
      Alive a{ArmState::idle, true, false};
      for (int k = 0; k < n; ++k) print(kAlivePeriodMs, encode(ids, a, tx.next(Offset::alive)));
      sent_alive += static_cast<unsigned>(n);
    } else if (s.rfind("locate:", 0) == 0 || s.rfind("track:", 0) == 0 || s.rfind("cancel:", 0) == 0) {
      PoseRequest r;
      r.command = s[0] == 'l' ? Command::locate : s[0] == 't' ? Command::track : Command::cancel;
      const char* p = std::strchr(s.c_str(), ':') + 1;
      r.request_id = static_cast<std::uint8_t>(std::atoi(p));
      const char* q = std::strchr(p, ':');
      r.timeout_ms = q ? static_cast<std::uint16_t>(std::atoi(q + 1)) : 0;
      r.frame = FrameSel::camera;
      r.select = SelectMode::nearest;
      print(0, encode(ids, r, tx.next(Offset::request)));
      ++sent_request;
    } else {
      std::fprintf(stderr, "sqpose-system-arm: unknown step '%s'\n", s.c_str());
      return 2;
    }
  }
  if (!state.empty()) {
    std::FILE* f = std::fopen(state.c_str(), "w");
    if (!f) return 1;
    std::fprintf(f, "%u %u\n", sent_alive, sent_request);
    std::fclose(f);
  }
  return 0;
}
