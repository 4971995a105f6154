// SPDX-License-Identifier: BSD-3-Clause
// The daemon's request side (docs/can-protocol.md, "Behaviour"): the LOCATE / TRACK / LEARN
// that runs, what PM_Status says of the requests, and the resend rule. State only: the
// daemon decides, logs and sends; each transition here returns the request id and state
// the status frame it sends carries. A status frame carries one request, so some answers
// are shown once (a refusal while another request runs, an ack) and the cyclic status goes
// on with another state afterwards.
#pragma once

#include <cstdint>

#include "sqpose/core/protocol/arm_protocol.hpp"
#include "sqpose/hal/clock.hpp"

namespace sqpose::app {

/// What PM_Status says of the requests: the request a state belongs to, and the state.
struct RequestStatus {
  std::uint8_t request_id = 0;
  protocol::RequestState state = protocol::RequestState::idle;
};

/// The last committed result's confidence and class, as PM_Status carries them. The
/// cyclic status repeats them for the request they belong to; a new request starts at 0.
struct ResultSummary {
  std::uint8_t confidence = 0;    ///< protocol::encode_confidence()
  std::uint8_t object_class = 0;  ///< the model slot matched or learned, 0: any object
};

class RequestTracker {
 public:
  // ---- the running request ----
  bool running() const noexcept { return active_; }
  /// The running request, or the last one after it ended.
  const protocol::PoseRequest& request() const noexcept { return req_; }
  /// +1 per accepted LOCATE / TRACK / LEARN: an analysis still belongs to the request it
  /// started for while this is unchanged.
  std::uint32_t generation() const noexcept { return generation_; }
  hal::MonoNs accepted_ns() const noexcept { return accepted_ns_; }
  hal::MonoNs deadline_ns() const noexcept { return deadline_ns_; }
  /// A frame was analysed for the request: its deadline ends it NO_TARGET, not TIMEOUT.
  bool analysed_any() const noexcept { return analysed_any_; }
  void note_analysed() noexcept { analysed_any_ = true; }
  /// True the first time it is called for a request (its first too-near target is logged).
  bool first_too_near() noexcept;

  // ---- what the status frame says ----
  RequestStatus status() const noexcept { return status_; }
  ResultSummary last_result() const noexcept { return last_result_; }

  /// A resend of the running request (its id) or of the request answered last: answered
  /// with the current status, not run again. The running request is checked by its own
  /// id because a refusal in between made another id the last answered.
  bool is_resend(const protocol::PoseRequest& r) const noexcept;

  // ---- transitions; each returns the status to send now ----
  /// An answer to `request_id` that the status keeps saying (CANCEL's, CLEAR_FAULTS' ack).
  RequestStatus answer(std::uint8_t request_id, protocol::RequestState s) noexcept;
  /// A refusal with `s`, shown once while a request runs (the status then goes back to
  /// it), kept otherwise.
  RequestStatus refuse(std::uint8_t request_id, protocol::RequestState s) noexcept;
  /// CANCEL: the running request stops; nothing of it is sent any more.
  void cancel_running() noexcept { active_ = false; }
  /// After CLEAR_FAULTS' ack: a running request goes on (CLEAR_FAULTS does not stop it) and
  /// the status says IN_PROGRESS for it again; with none the status says IDLE.
  void after_clear_faults() noexcept;
  /// Runs `r`, accepted at now_ns, its result due at deadline_ns. \return the ack
  /// (ACCEPTED); the status says IN_PROGRESS after it.
  RequestStatus begin(const protocol::PoseRequest& r, hal::MonoNs now_ns, hal::MonoNs deadline_ns) noexcept;
  /// Ends the running request with `s`.
  RequestStatus end(protocol::RequestState s) noexcept;
  /// The status that commits a result of the running request (RESULT_READY); the tracker
  /// says so only once the commit went out (committed()).
  RequestStatus commit_status() const noexcept { return {req_.request_id, protocol::RequestState::result_ready}; }
  /// The commit went out: TRACK goes on (IN_PROGRESS between commits), LOCATE and LEARN end
  /// with RESULT_READY.
  void committed(ResultSummary result) noexcept;

 private:
  bool active_ = false;
  protocol::PoseRequest req_{};
  std::uint32_t generation_ = 0;
  hal::MonoNs accepted_ns_ = 0, deadline_ns_ = 0;
  bool analysed_any_ = false;
  bool logged_too_near_ = false;
  RequestStatus status_{};
  ResultSummary last_result_{};
  bool have_last_answer_ = false;
  std::uint8_t last_answer_id_ = 0;  ///< the last request id answered (resend detection)
};

}  // namespace sqpose::app
