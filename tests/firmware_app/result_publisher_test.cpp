// SPDX-License-Identifier: BSD-3-Clause
// The daemon's transmit side on its own, over a link that refuses chosen frames: a refused
// frame uses no alive counter (the next frame of that message carries the same one), the
// first refused data frame ends the result, every result takes the next tag, and refusals
// are counted.
#include <gtest/gtest.h>

#include <vector>

#include "sqpose/app/daemon.hpp"
#include "sqpose/app/result_publisher.hpp"

namespace sqpose::app {
namespace {

using protocol::Offset;

/// A CanLink that keeps what it sends and refuses the sends whose number (from 0) is in
/// `refuse` with Errc::busy.
class RecordingLink final : public hal::CanLink {
 public:
  Status send(const CanFrame& frame, int /*timeout_ms*/) override {
    const int n = sends_++;
    for (int r : refuse) {
      if (r == n) return Status(Errc::busy, "TX queue full");
    }
    sent.push_back(frame);
    return {};
  }
  Result<CanFrame> receive(int /*timeout_ms*/) override { return unexpected(Errc::timeout, "nothing"); }
  Status set_filters(std::span<const hal::CanFilter> /*filters*/) override { return {}; }
  hal::LinkState state() const noexcept override { return hal::LinkState::error_active; }
  hal::CanStats stats() const noexcept override { return {}; }

  std::vector<int> refuse;
  std::vector<CanFrame> sent;

 private:
  int sends_ = 0;
};

void ignore(void*, Level, const char*) {}

struct PublisherTest : ::testing::Test {
  RecordingLink link;
  Log log{&ignore, nullptr};
  DaemonStats stats;
  protocol::MessageIds ids;
  ResultPublisher pub{link, ids, log, stats};

  protocol::Message decoded(std::size_t i) const {
    auto m = protocol::decode(ids, link.sent.at(i));
    EXPECT_TRUE(m.has_value());
    return m ? *m : protocol::Message{};
  }
};

TEST_F(PublisherTest, EveryResultTakesTheNextTagAndItsFourCounters) {
  const protocol::ObjectResult r;
  for (int k = 0; k < 17; ++k) ASSERT_TRUE(pub.send_result(r));
  ASSERT_EQ(link.sent.size(), 17u * 4);
  for (std::size_t k = 0; k < 17; ++k) {
    for (std::size_t p = 0; p < 4; ++p) {
      const protocol::Message m = decoded(4 * k + p);
      EXPECT_EQ(m.tag, k % protocol::kMaxResultTag + 1);
      EXPECT_EQ(m.counter, k % 16);
    }
  }
  EXPECT_EQ(pub.tag(), 2) << "17 results: 1..15, 1, 2";
}

TEST_F(PublisherTest, ARefusedDataFrameEndsTheResultAndUsesNoCounter) {
  const protocol::ObjectResult r;
  link.refuse = {5};  // the second result's orientation frame
  ASSERT_TRUE(pub.send_result(r));
  EXPECT_FALSE(pub.send_result(r));
  ASSERT_EQ(link.sent.size(), 5u) << "position went out; orientation refused; size and shape not tried";
  EXPECT_EQ(stats.tx_errors, 1u);
  ASSERT_TRUE(pub.send_result(r));
  ASSERT_EQ(link.sent.size(), 9u);
  EXPECT_EQ(decoded(5).kind, protocol::Kind::position);
  EXPECT_EQ(decoded(5).counter, 2) << "position used 0 and 1";
  EXPECT_EQ(decoded(6).counter, 1) << "orientation's refused frame used none";
  EXPECT_EQ(decoded(7).counter, 1);
  EXPECT_EQ(decoded(8).counter, 1);
  EXPECT_EQ(decoded(8).tag, 3) << "the unsent result still took tag 2";
}

TEST_F(PublisherTest, ARefusedStatusUsesNoCounterAndIsCounted) {
  protocol::StatusMsg m;
  m.request_id = 4;
  link.refuse = {1, 2};
  EXPECT_TRUE(pub.send_status(m));
  EXPECT_FALSE(pub.send_status(m));
  EXPECT_FALSE(pub.send_status(m));
  EXPECT_TRUE(pub.send_status(m));
  ASSERT_EQ(link.sent.size(), 2u);
  EXPECT_EQ(decoded(0).counter, 0);
  EXPECT_EQ(decoded(1).counter, 1);
  EXPECT_EQ(decoded(1).status.request_id, 4);
  EXPECT_EQ(stats.status_sent, 2u);
  EXPECT_EQ(stats.tx_errors, 2u);
}

}  // namespace
}  // namespace sqpose::app
