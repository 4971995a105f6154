// SPDX-License-Identifier: BSD-3-Clause
// The soak: the simulated board answering requests for a long run, every answer checked
// as the arm would check it. One cycle is ten requests: LOCATE (camera frame, nearest),
// LOCATE (base frame, largest), TRACK (three results), LOCATE while it runs (BUSY),
// CANCEL, LEARN slot k, LOCATE class k, LOCATE of a class beyond the slots (INVALID), a
// resend of that one (answered again, not re-run), CLEAR_FAULTS. A request is lost when
// its acknowledgement does not arrive within 20 ms of simulated time, or when a LOCATE /
// LEARN / TRACK does not get its results; a result is wrong when it was captured before
// its request or is not within 2 cm of one of the scene's objects.
// Used by `sqposed-sim --soak N` and tests/sim/daemon_soak_test.cpp.
// Allocation: none per request (the arm's records are cleared, capacity kept).
#pragma once

#include <csignal>
#include <cstdint>

#include "sqpose/sim/sim_board.hpp"

namespace sqpose::app::sim {

struct SoakReport {
  std::uint64_t requests = 0;       ///< sent (resends included)
  std::uint64_t acked = 0;          ///< echoed with the expected state within 20 ms
  std::uint64_t lost = 0;           ///< no (or a wrong) acknowledgement, or results missing
  std::uint64_t results = 0;        ///< committed results received
  std::uint64_t wrong_results = 0;  ///< stale (captured before the request) or not a scene object
  std::uint64_t cycles = 0;
  std::int64_t max_ack_ns = 0;
  std::uint64_t sim_ms = 0;         ///< simulated time
  long rss_kb = 0;                  ///< resident set now (/proc/self/statm)
  const char* first_failure = nullptr;  ///< static text
};

struct SoakOptions {
  std::uint64_t requests = 300;  ///< stops after the cycle that reaches it
  /// Called every `report_every` requests (0: never) with the report so far.
  void (*progress)(void* ctx, const SoakReport& r) = nullptr;
  void* ctx = nullptr;
  std::uint64_t report_every = 0;
  const volatile std::sig_atomic_t* stop = nullptr;  ///< nonzero: stop after this cycle
  void (*each_cycle)(void* ctx) = nullptr;           ///< after every cycle (signals, logs)
};

/// Resident set size of this process in kB (0 if unknown).
long resident_kb() noexcept;

/// Runs cycles on a started, READY board until `o.requests` requests were sent.
SoakReport run_soak(SimBoard& b, const SoakOptions& o);

}  // namespace sqpose::app::sim
