// SPDX-License-Identifier: BSD-3-Clause
// The daemon's request tracker on its own: which request id and state each status frame
// carries (answers kept, refusals shown once while a request runs), resend detection, the
// commit of a TRACK against a LOCATE, and CLEAR_FAULTS during a request. The daemon tests
// (daemon_sim_test.cpp) check the same rules end to end on the bus.
#include <gtest/gtest.h>

#include "sqpose/app/request_tracker.hpp"

namespace sqpose::app {
namespace {

using protocol::Command;
using protocol::PoseRequest;
using protocol::RequestState;

PoseRequest req(std::uint8_t id, Command c) {
  PoseRequest r;
  r.request_id = id;
  r.command = c;
  return r;
}

void expect_status(RequestStatus s, std::uint8_t id, RequestState state) {
  EXPECT_EQ(s.request_id, id);
  EXPECT_EQ(s.state, state);
}

TEST(RequestTracker, AnAcceptedRequestIsAckedThenInProgressUntilItEnds) {
  RequestTracker t;
  EXPECT_FALSE(t.running());
  expect_status(t.status(), 0, RequestState::idle);
  expect_status(t.begin(req(7, Command::locate), 100, 1100), 7, RequestState::accepted);
  EXPECT_TRUE(t.running());
  EXPECT_EQ(t.accepted_ns(), 100);
  EXPECT_EQ(t.deadline_ns(), 1100);
  expect_status(t.status(), 7, RequestState::in_progress);
  expect_status(t.end(RequestState::timeout), 7, RequestState::timeout);
  EXPECT_FALSE(t.running());
  expect_status(t.status(), 7, RequestState::timeout);
}

TEST(RequestTracker, ARefusalWhileARequestRunsIsShownOnceTheStatusStaysWithTheRequest) {
  RequestTracker t;
  (void)t.begin(req(7, Command::track), 0, 1000);
  expect_status(t.refuse(8, RequestState::busy), 8, RequestState::busy);
  expect_status(t.status(), 7, RequestState::in_progress);
  // With none running the refusal is what the status says from then on.
  (void)t.end(RequestState::cancelled);
  expect_status(t.refuse(9, RequestState::estop), 9, RequestState::estop);
  expect_status(t.status(), 9, RequestState::estop);
}

TEST(RequestTracker, ResendsAreTheRunningIdOrTheLastAnswered) {
  RequestTracker t;
  EXPECT_FALSE(t.is_resend(req(7, Command::locate)));
  (void)t.begin(req(7, Command::track), 0, 1000);
  EXPECT_TRUE(t.is_resend(req(7, Command::track)));
  (void)t.refuse(8, RequestState::busy);
  EXPECT_TRUE(t.is_resend(req(8, Command::locate))) << "the last answered";
  EXPECT_TRUE(t.is_resend(req(7, Command::track))) << "still running, though not the last answered";
  EXPECT_FALSE(t.is_resend(req(9, Command::locate)));
  t.cancel_running();
  (void)t.answer(10, RequestState::cancelled);
  EXPECT_FALSE(t.is_resend(req(7, Command::track))) << "no longer running nor last answered";
  EXPECT_TRUE(t.is_resend(req(10, Command::cancel)));
}

TEST(RequestTracker, TrackGoesOnAfterACommitLocateEnds) {
  RequestTracker t;
  (void)t.begin(req(3, Command::track), 0, 1000);
  expect_status(t.commit_status(), 3, RequestState::result_ready);
  expect_status(t.status(), 3, RequestState::in_progress);  // not before the commit went out
  t.committed({150, 0});
  EXPECT_TRUE(t.running());
  expect_status(t.status(), 3, RequestState::in_progress);
  EXPECT_EQ(t.last_result().confidence, 150);
  t.cancel_running();
  (void)t.begin(req(4, Command::locate), 0, 1000);
  EXPECT_EQ(t.last_result().confidence, 0) << "a new request starts with no result";
  t.committed({120, 2});
  EXPECT_FALSE(t.running());
  expect_status(t.status(), 4, RequestState::result_ready);
  EXPECT_EQ(t.last_result().object_class, 2);
}

TEST(RequestTracker, ClearFaultsKeepsARunningRequestOrSaysIdle) {
  RequestTracker t;
  (void)t.begin(req(5, Command::track), 0, 1000);
  expect_status(t.answer(6, RequestState::accepted), 6, RequestState::accepted);
  t.after_clear_faults();
  EXPECT_TRUE(t.running());
  expect_status(t.status(), 5, RequestState::in_progress);
  t.cancel_running();
  (void)t.answer(7, RequestState::accepted);
  t.after_clear_faults();
  expect_status(t.status(), 7, RequestState::idle);
}

TEST(RequestTracker, EachRequestHasANewGenerationAndItsOwnTooNearLog) {
  RequestTracker t;
  (void)t.begin(req(1, Command::locate), 0, 1000);
  const std::uint32_t g = t.generation();
  EXPECT_FALSE(t.analysed_any());
  t.note_analysed();
  EXPECT_TRUE(t.analysed_any());
  EXPECT_TRUE(t.first_too_near());
  EXPECT_FALSE(t.first_too_near());
  (void)t.end(RequestState::no_target);
  (void)t.begin(req(2, Command::locate), 0, 1000);
  EXPECT_EQ(t.generation(), g + 1);
  EXPECT_FALSE(t.analysed_any());
  EXPECT_TRUE(t.first_too_near());
}

}  // namespace
}  // namespace sqpose::app
