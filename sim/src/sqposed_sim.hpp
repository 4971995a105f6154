// SPDX-License-Identifier: BSD-3-Clause
// sqposed-sim's pieces (see main.cpp): its arguments and the one-request run.
#pragma once

#include <cstdint>
#include <string>

#include "sqpose/core/protocol/arm_protocol.hpp"
#include "sqpose/sim/sim_board.hpp"

#ifndef SQPOSE_VERSION
#define SQPOSE_VERSION "unknown"
#endif

namespace sqpose::app::sim {

struct SimArgs {
  protocol::Command command = protocol::Command::locate;
  protocol::FrameSel frame = protocol::FrameSel::robot_base;
  protocol::SelectMode select = protocol::SelectMode::nearest;
  std::uint64_t seed = 7;
  bool table_scene = false;
  bool verbose = false;
  std::string config;      ///< empty: the defaults
  std::uint64_t soak = 0;  ///< > 0: answer this many requests (run_soak) and report
};

/// On a started, READY board: the arm sends one request (a.command, a.frame, a.select);
/// prints the acknowledgement, the committed result beside the scene's truth, the error,
/// the stage times and the bus counters. \return 0 when the committed object is the one
/// the select mode designates and its centre is within 20 mm, else 1.
int run_one_request(SimBoard& b, const SimArgs& a);

}  // namespace sqpose::app::sim
