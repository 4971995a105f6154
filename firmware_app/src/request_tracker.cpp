// SPDX-License-Identifier: BSD-3-Clause
// The daemon's request side: see request_tracker.hpp.
#include "sqpose/app/request_tracker.hpp"

namespace sqpose::app {

using protocol::RequestState;

bool RequestTracker::first_too_near() noexcept {
  if (logged_too_near_) return false;
  logged_too_near_ = true;
  return true;
}

bool RequestTracker::is_resend(const protocol::PoseRequest& r) const noexcept {
  const bool resends_running = active_ && r.request_id == req_.request_id;
  return resends_running || (have_last_answer_ && r.request_id == last_answer_id_);
}

RequestStatus RequestTracker::answer(std::uint8_t request_id, RequestState s) noexcept {
  have_last_answer_ = true;
  last_answer_id_ = request_id;
  status_ = {request_id, s};
  return status_;
}

RequestStatus RequestTracker::refuse(std::uint8_t request_id, RequestState s) noexcept {
  have_last_answer_ = true;
  last_answer_id_ = request_id;
  const RequestStatus shown{request_id, s};
  if (!active_) status_ = shown;
  return shown;
}

void RequestTracker::after_clear_faults() noexcept {
  if (active_) {
    status_ = {req_.request_id, RequestState::in_progress};
  } else {
    status_.state = RequestState::idle;  // the cyclic status says IDLE from now on
  }
}

RequestStatus RequestTracker::begin(const protocol::PoseRequest& r, hal::MonoNs now_ns,
                                    hal::MonoNs deadline_ns) noexcept {
  active_ = true;
  ++generation_;
  req_ = r;
  accepted_ns_ = now_ns;
  deadline_ns_ = deadline_ns;
  analysed_any_ = false;
  logged_too_near_ = false;
  last_result_ = {};
  const RequestStatus ack = answer(r.request_id, RequestState::accepted);
  status_.state = RequestState::in_progress;
  return ack;
}

RequestStatus RequestTracker::end(RequestState s) noexcept {
  active_ = false;
  status_ = {req_.request_id, s};
  return status_;
}

void RequestTracker::committed(ResultSummary result) noexcept {
  last_result_ = result;
  if (req_.command == protocol::Command::track) {
    status_ = {req_.request_id, RequestState::in_progress};  // between commits
  } else {
    active_ = false;
    status_ = {req_.request_id, RequestState::result_ready};
  }
}

}  // namespace sqpose::app
