// SPDX-License-Identifier: BSD-3-Clause
// The daemon's signals: see signals.hpp.
#include "sqpose/app/signals.hpp"

#include <signal.h>

namespace sqpose::app {
namespace {

volatile std::sig_atomic_t g_stop = 0;
volatile std::sig_atomic_t g_hup = 0;
void on_stop(int) { g_stop = 1; }
void on_hup(int) { g_hup = 1; }

}  // namespace

void install_signal_handlers() noexcept {
  struct sigaction sa {};
  sa.sa_handler = on_stop;
  sigaction(SIGTERM, &sa, nullptr);
  sigaction(SIGINT, &sa, nullptr);
  struct sigaction hup {};
  hup.sa_handler = on_hup;
  sigaction(SIGHUP, &hup, nullptr);
}

const volatile std::sig_atomic_t* stop_flag() noexcept { return &g_stop; }

void note_hup(const Log& log, const std::string& path) {
  if (!g_hup) return;
  g_hup = 0;
  log.write(Level::notice, "SIGHUP: the configuration (%s) is read only at start-up; nothing reloaded "
            "(restart sqposed to apply a change)", path.c_str());
}

}  // namespace sqpose::app
