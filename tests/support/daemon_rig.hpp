// SPDX-License-Identifier: BSD-3-Clause
// The daemon tests' rig: a simulated board (sqpose/sim/sim_board.hpp) started and run until
// READY, a fixture holding one, and the questions the tests ask of what crossed the bus.
// For the tests of sqposed on the simulated board (daemon_*_test.cpp); links sqpose::sim.
#pragma once

#include <gtest/gtest.h>

#include <cstddef>
#include <cstdint>
#include <memory>

#include "sqpose/sim/sim_board.hpp"

namespace sqpose::app::sim {

using protocol::Command;
using protocol::FrameSel;
using protocol::ModuleState;
using protocol::RequestState;
using protocol::SelectMode;
inline constexpr hal::MonoNs kMs = hal::kNsPerMs;

/// Starts `b` and runs it until READY (250 ms of alive and depth frames). A failure is a
/// fatal one: wrap the call in ASSERT_NO_FATAL_FAILURE to stop the test there.
inline void start_ready(SimBoard& b) {
  ASSERT_TRUE(b.start().ok());
  b.run_for(250);
  ASSERT_EQ(b.daemon().module_state(), ModuleState::ready);
}

/// A board made with `o`, started and READY (start_ready()).
inline std::unique_ptr<SimBoard> ready_board(const SimOptions& o = {}) {
  auto b = std::make_unique<SimBoard>(o);
  start_ready(*b);
  return b;
}

/// The fixture: `b` is a READY board when the test body starts (it does not start if the
/// board did not get there). A fixture of its own overrides opts() for other options.
struct DaemonRig : ::testing::Test {
  virtual SimOptions opts() { return {}; }
  void SetUp() override { b = ready_board(opts()); }

  /// The last status the arm received.
  protocol::StatusMsg last_status() const { return b->arm().statuses().back().status; }
  /// The first status echoing `id` the arm received at or after `since`, or nullptr.
  const StatusRecord* echo(std::uint8_t id, hal::MonoNs since) const { return b->arm().first_echo(id, since); }
  /// Runs until the arm holds `n` results or `ms` pass. \return true when it holds them.
  bool wait_results(std::size_t n, int ms) {
    return b->run_until([&] { return b->arm().results().size() >= n; }, ms);
  }

  std::unique_ptr<SimBoard> b;
};

}  // namespace sqpose::app::sim
