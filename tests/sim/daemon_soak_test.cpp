// SPDX-License-Identifier: BSD-3-Clause
// The soak (sim/include/sqpose/sim/soak.hpp) in the normal suite: a short run
// by default (100 requests, 30 under an emulator), SQPOSE_SOAK_REQUESTS=N for a long
// one. After one warm-up cycle, every request is acknowledged within 20 ms with the state
// it should have, every LOCATE / LEARN / TRACK gets its results, none stale or made up,
// nothing is allocated, and the resident set stays flat.
#include <gtest/gtest.h>

#include <cstdio>
#include <cstdlib>

#include "alloc_counter.hpp"
#include "test_env.hpp"
#include "sqpose/sim/soak.hpp"

namespace sqpose::app::sim {
namespace {

std::uint64_t requested() {
  // Under an emulator (the cross builds' tests) a shorter default: the host suite runs 100.
  const std::uint64_t fallback = test::emulated() ? 30 : 100;
  const char* e = std::getenv("SQPOSE_SOAK_REQUESTS");
  if (!e || !*e) return fallback;
  const unsigned long long n = std::strtoull(e, nullptr, 10);
  return n > 0 ? n : fallback;
}

TEST(DaemonSoak, AnswersEveryRequestWithoutGrowing) {
  SimBoard b;
  ASSERT_TRUE(b.start().ok());
  b.run_for(250);
  SoakOptions warm;
  warm.requests = 10;  // one cycle: every path taken once
  const SoakReport w = run_soak(b, warm);
  ASSERT_EQ(w.lost, 0u) << w.first_failure;
  const long rss0 = resident_kb();

  SoakOptions o;
  o.requests = requested();
  test::AllocationScope scope;
  const SoakReport r = run_soak(b, o);
  const std::int64_t allocations = scope.count();
  std::printf("soak: %llu requests, %llu cycles, %llu acked (max %.0f ms), %llu lost, %llu results, %llu wrong, "
              "%.1f s simulated; %lld allocations; RSS %ld -> %ld kB\n",
              static_cast<unsigned long long>(r.requests), static_cast<unsigned long long>(r.cycles),
              static_cast<unsigned long long>(r.acked), static_cast<double>(r.max_ack_ns) * 1e-6,
              static_cast<unsigned long long>(r.lost), static_cast<unsigned long long>(r.results),
              static_cast<unsigned long long>(r.wrong_results), static_cast<double>(r.sim_ms) * 1e-3,
              static_cast<long long>(allocations), rss0, r.rss_kb);
  EXPECT_GE(r.requests, o.requests);
  EXPECT_EQ(r.acked, r.requests) << (r.first_failure ? r.first_failure : "");
  EXPECT_EQ(r.lost, 0u) << (r.first_failure ? r.first_failure : "");
  EXPECT_EQ(r.wrong_results, 0u);
  EXPECT_GE(r.results, 7 * r.cycles) << "LOCATE x3, LEARN and three TRACK results a cycle";
  EXPECT_EQ(allocations, 0) << (test::counts_malloc() ? "" : "(operator new only: sanitizer build)");
  // Nothing is allocated; the resident set may still grow by workspace pages touched for
  // the first time, never by more than a little.
  if (rss0 > 0) {
    EXPECT_LE(r.rss_kb - rss0, 2048) << "kB";
  }
}

}  // namespace
}  // namespace sqpose::app::sim
