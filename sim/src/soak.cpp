// SPDX-License-Identifier: BSD-3-Clause
// The soak: see soak.hpp.
#include "sqpose/sim/soak.hpp"

#include <fcntl.h>
#include <unistd.h>

#include <algorithm>
#include <cstdlib>

namespace sqpose::app::sim {
namespace {

using protocol::Command;
using protocol::FrameSel;
using protocol::RequestState;
using protocol::SelectMode;
constexpr hal::MonoNs kMs = hal::kNsPerMs;

struct Run {
  SimBoard& b;
  SoakReport& r;

  void fail(const char* why) {
    ++r.lost;
    if (!r.first_failure) r.first_failure = why;
  }
  /// Waits for the echo of `id` sent at `since`: within 20 ms and in state `want`.
  void ack(std::uint8_t id, hal::MonoNs since, RequestState want, const char* why) {
    ++r.requests;
    b.run_until([&] { return b.arm().first_echo(id, since) != nullptr; }, 25);
    const StatusRecord* e = b.arm().first_echo(id, since);
    if (!e || e->at_ns - since > 20 * kMs || e->status.state != want) {
      fail(why);
      return;
    }
    ++r.acked;
    r.max_ack_ns = std::max<std::int64_t>(r.max_ack_ns, e->at_ns - since);
  }
  /// Every result received since the arm was cleared: fresh and a real object.
  void check_results(hal::MonoNs request_ns, FrameSel frame) {
    for (const protocol::CommittedResult& c : b.arm().results()) {
      ++r.results;
      const Superquadric got = b.to_camera(c.result, frame);
      const int k = b.nearest_truth(got.t);
      const bool real = k >= 0 && (b.scene().objects[static_cast<std::size_t>(k)].t - got.t).norm() < 0.02;
      if (c.capture_ns < request_ns - 4 * kMs || !real) {
        ++r.wrong_results;
        if (!r.first_failure) r.first_failure = "a stale or made-up result";
      }
    }
  }
  /// LOCATE or LEARN: acked, then exactly one result.
  void find(Command c, FrameSel frame, std::uint8_t cls, SelectMode select, const char* why) {
    b.arm().clear();
    const hal::MonoNs t = b.clock().now_ns();
    const std::uint8_t id = b.arm().request(c, frame, cls, select);
    ack(id, t, RequestState::accepted, why);
    b.run_until([&] { return !b.arm().results().empty(); }, 1100);
    b.run_for(1);
    if (b.arm().results().size() != 1 || b.arm().results().front().status.request_id != id) fail(why);
    if (c == Command::learn && !b.arm().results().empty() && b.arm().results().front().status.object_class != cls) {
      fail("LEARN did not store its slot");
    }
    check_results(t, frame);
  }
};

}  // namespace

long resident_kb() noexcept {
  // open/read, not fopen: no allocation.
  const int fd = ::open("/proc/self/statm", O_RDONLY | O_CLOEXEC);
  if (fd < 0) return 0;
  char buf[128];
  const ssize_t n = ::read(fd, buf, sizeof buf - 1);
  ::close(fd);
  if (n <= 0) return 0;
  buf[n] = '\0';
  char* p = buf;
  (void)std::strtol(p, &p, 10);  // size
  const long pages = std::strtol(p, &p, 10);
  return pages * (::sysconf(_SC_PAGESIZE) / 1024);
}

SoakReport run_soak(SimBoard& b, const SoakOptions& o) {
  SoakReport r;
  Run run{b, r};
  const hal::MonoNs start = b.clock().now_ns();
  std::uint64_t next_report = o.report_every;
  while (r.requests < o.requests && !(o.stop && *o.stop)) {
    const auto k = static_cast<std::uint8_t>(r.cycles % 3 + 1);
    run.find(Command::locate, FrameSel::camera, 0, SelectMode::nearest, "LOCATE (camera, nearest)");
    run.find(Command::locate, FrameSel::robot_base, 0, SelectMode::largest, "LOCATE (base, largest)");
    // TRACK: three results, a LOCATE refused BUSY meanwhile, CANCEL, then silence.
    b.arm().clear();
    hal::MonoNs t = b.clock().now_ns();
    std::uint8_t id = b.arm().request(Command::track);
    run.ack(id, t, RequestState::accepted, "TRACK");
    const hal::MonoNs track_ns = t;
    if (!b.run_until([&] { return b.arm().results().size() >= 3; }, 400)) run.fail("TRACK results");
    t = b.clock().now_ns();
    id = b.arm().request(Command::locate);
    run.ack(id, t, RequestState::busy, "LOCATE while TRACK (BUSY)");
    t = b.clock().now_ns();
    id = b.arm().request(Command::cancel);
    run.ack(id, t, RequestState::cancelled, "CANCEL");
    const std::uint64_t data = b.arm().data_frames();
    b.run_for(40);
    if (b.arm().data_frames() != data) run.fail("data after the CANCEL ack");
    run.check_results(track_ns, FrameSel::camera);
    // LEARN slot k (the largest object), then LOCATE it by class.
    run.find(Command::learn, FrameSel::camera, k, SelectMode::largest, "LEARN");
    run.find(Command::locate, FrameSel::camera, k, SelectMode::nearest, "LOCATE class k");
    // INVALID, its resend, CLEAR_FAULTS.
    b.arm().clear();
    t = b.clock().now_ns();
    id = b.arm().request(Command::locate, FrameSel::camera, 9);
    run.ack(id, t, RequestState::invalid, "INVALID class");
    b.run_for(1);
    t = b.clock().now_ns();
    b.arm().resend();
    run.ack(id, t, RequestState::invalid, "resend");
    t = b.clock().now_ns();
    id = b.arm().request(Command::clear_faults);
    run.ack(id, t, RequestState::accepted, "CLEAR_FAULTS");
    b.run_for(5);
    ++r.cycles;
    if (o.each_cycle) o.each_cycle(o.ctx);
    r.sim_ms = static_cast<std::uint64_t>((b.clock().now_ns() - start) / kMs);
    if (o.progress && o.report_every && r.requests >= next_report) {
      r.rss_kb = resident_kb();
      o.progress(o.ctx, r);
      next_report += o.report_every;
    }
  }
  r.sim_ms = static_cast<std::uint64_t>((b.clock().now_ns() - start) / kMs);
  r.rss_kb = resident_kb();
  return r;
}

}  // namespace sqpose::app::sim
