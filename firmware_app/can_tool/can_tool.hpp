// SPDX-License-Identifier: BSD-3-Clause
// sqpose-can, the bring-up tool: speaks the arm protocol as the arm controller would.
//
//   sqpose-can IFACE locate|track|learn|cancel|clear-faults [options]
//       sends AC_Alive every 100 ms, the request (resent with the same RequestId if no
//       echo within 50 ms, at most 3 times), prints every frame from the PM decoded and
//       every committed result; ends when the request reaches a final state (TRACK: after
//       --listen-ms) or after --listen-ms
//   sqpose-can IFACE monitor [--listen-ms N]     prints the PM's frames (sends AC_Alive)
//   sqpose-can decode [FILE|-]                   decodes candump output (either format)
//
// The logic is a library over any CanLink so tests run it against the daemon on the
// simulated bus; main.cpp binds it to SocketCAN.
#pragma once

#include <functional>
#include <iosfwd>
#include <string>
#include <vector>

#include "sqpose/core/protocol/arm_protocol.hpp"
#include "sqpose/hal/can_link.hpp"
#include "sqpose/hal/clock.hpp"

namespace sqpose::can_tool {

struct Options {
  std::string interface;
  std::string action;  ///< locate, track, learn, cancel, clear-faults, monitor
  protocol::MessageIds ids{};
  protocol::FrameSel frame = protocol::FrameSel::camera;
  protocol::SelectMode select = protocol::SelectMode::nearest;
  std::uint8_t target_class = 0;
  std::uint8_t request_id = 1;
  std::uint16_t timeout_ms = 0;
  int listen_ms = 2000;
};

/// Parses argv (after the program name). \return "" or the error message (usage).
std::string parse(const std::vector<std::string>& args, Options& o);

/// Runs a request or the monitor on `link`. `idle` is called whenever nothing was
/// received (a test steps the simulated daemon and its clock there; the real tool does
/// nothing: receive() already waited). \return 0: the request ended with a result or the
/// monitor ran its time; 1: it ended otherwise (refused, no target, timeout, no answer).
int run(const Options& o, hal::CanLink& link, const hal::Clock& clock, const std::function<void()>& idle,
        std::ostream& out);

/// Decodes candump lines ("can0  688   [8]  3E 36 ..." or "(ts) can0 688#3E36...") as the
/// arm would: checks, counters, commits. \return 0, or 1 if no line could be read.
int decode(std::istream& in, const protocol::MessageIds& ids, std::ostream& out);

/// One frame as text (also used by decode): "688 [3e 36 ...] PM_Status ...".
std::string describe(const protocol::Message& m, const CanFrame& f);
std::string describe(const protocol::CommittedResult& r);

}  // namespace sqpose::can_tool
