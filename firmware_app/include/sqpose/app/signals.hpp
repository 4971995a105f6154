// SPDX-License-Identifier: BSD-3-Clause
// The daemon's signals, shared by the board loop (sqposed) and the soak on the simulated
// board (sqposed-sim --soak): SIGTERM and SIGINT ask the loop to stop; SIGHUP neither stops
// it nor reloads anything (the configuration is read once at start-up; restart to apply a
// changed file), it is only logged. The handlers set flags; the loop reads them.
#pragma once

#include <csignal>
#include <string>

#include "sqpose/app/log.hpp"

namespace sqpose::app {

/// Installs the handlers for SIGTERM, SIGINT and SIGHUP.
void install_signal_handlers() noexcept;

/// The flag SIGTERM / SIGINT set (nonzero: stop).
const volatile std::sig_atomic_t* stop_flag() noexcept;
inline bool stop_requested() noexcept { return *stop_flag() != 0; }

/// After a SIGHUP: logs once that the configuration at `path` is not reloaded.
void note_hup(const Log& log, const std::string& path);

}  // namespace sqpose::app
