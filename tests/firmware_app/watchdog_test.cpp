// SPDX-License-Identifier: BSD-3-Clause
// The service-manager side: the daemon kicks the watchdog only while healthy (status
// schedule kept on a live link), and SdNotify really speaks sd_notify to a NOTIFY_SOCKET.
#include <gtest/gtest.h>

#include <sys/socket.h>
#include <sys/un.h>
#include <unistd.h>

#include <cstdlib>
#include <string>

#include "sqpose/app/daemon.hpp"
#include "sqpose/sim/sim_board.hpp"

namespace sqpose::app {
namespace {

struct CountingWatchdog final : Watchdog {
  hal::MonoNs interval_ns() const noexcept override { return 200 * hal::kNsPerMs; }
  void ready() noexcept override { ++readies; }
  void kick() noexcept override { ++kicks; }
  void status(const char* t) noexcept override { last_status = t; }
  void stopping() noexcept override { ++stops; }
  int readies = 0, kicks = 0, stops = 0;
  std::string last_status;
};

TEST(Watchdog, KickedOnlyWhileTheLoopIsHealthy) {
  hal::ManualClock clock(1'000'000'000);
  hal::MockCanBus bus;
  sim::SimDepthSource depth(sim::demo_scene(), sim::sim_camera(), 1, clock);
  CountingWatchdog wd;
  Log log([](void*, Level, const char*) {}, nullptr);
  ModelStore models("/nonexistent-dir/models.txt", 8);
  Config c;
  c.estop_line.clear();
  c.led_line.clear();
  Daemon d(c, {bus.a(), depth, nullptr, clock, wd, log, models});
  ASSERT_TRUE(d.start().ok());
  EXPECT_EQ(wd.readies, 1);
  for (int i = 0; i < 1000; ++i) {
    d.step();
    clock.advance_ms(1);
  }
  EXPECT_TRUE(d.healthy());
  EXPECT_GE(wd.kicks, 9);  // every 100 ms (half the interval)
  EXPECT_LE(wd.kicks, 10);
  bus.unplug();  // the CAN adapter is gone: status frames cannot go out
  const int kicks = wd.kicks;
  for (int i = 0; i < 1000; ++i) {
    d.step();
    clock.advance_ms(1);
  }
  EXPECT_FALSE(d.healthy());
  EXPECT_EQ(wd.kicks, kicks) << "no kick without a live link: systemd restarts us";
  d.stop();
  EXPECT_EQ(wd.stops, 1);
}

TEST(SdNotify, SendsReadyWatchdogAndStatusToTheNotifySocket) {
  const int s = ::socket(AF_UNIX, SOCK_DGRAM | SOCK_CLOEXEC, 0);
  ASSERT_GE(s, 0);
  sockaddr_un a{};
  a.sun_family = AF_UNIX;
  const std::string path = "/tmp/sqpose-notify-" + std::to_string(::getpid());
  std::snprintf(a.sun_path, sizeof a.sun_path, "%s", path.c_str());
  ::unlink(path.c_str());
  ASSERT_EQ(::bind(s, reinterpret_cast<sockaddr*>(&a), sizeof a), 0);
  ::setenv("NOTIFY_SOCKET", path.c_str(), 1);
  ::setenv("WATCHDOG_USEC", "2000000", 1);
  ::setenv("WATCHDOG_PID", std::to_string(::getpid()).c_str(), 1);
  {
    SdNotify n;
    EXPECT_EQ(n.interval_ns(), 2'000'000'000);
    n.ready();
    n.kick();
    n.status("READY");
    EXPECT_GT(n.last_result(), 0);
  }
  auto next = [&] {
    char buf[256];
    const ssize_t r = ::recv(s, buf, sizeof buf - 1, MSG_DONTWAIT);
    return r > 0 ? std::string(buf, static_cast<std::size_t>(r)) : std::string();
  };
  EXPECT_EQ(next(), "READY=1");
  EXPECT_EQ(next(), "WATCHDOG=1");
  EXPECT_EQ(next(), "STATUS=READY");
  ::unsetenv("NOTIFY_SOCKET");
  ::unsetenv("WATCHDOG_USEC");
  ::unsetenv("WATCHDOG_PID");
  ::close(s);
  ::unlink(path.c_str());
  SdNotify off;  // not under systemd: nothing to do, nothing fails
  EXPECT_EQ(off.interval_ns(), 0);
  off.kick();
  EXPECT_EQ(off.last_result(), 0);
}

}  // namespace
}  // namespace sqpose::app
