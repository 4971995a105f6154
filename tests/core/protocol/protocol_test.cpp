// SPDX-License-Identifier: BSD-3-Clause
// The arm protocol codec: CRC, the documented test vectors (and that docs/can-protocol.md
// lists exactly these), field round trips and saturation, the counter rule, the receiver's
// rejections (each counted once), result assembly by commit, and a random-frame fuzz.
#include <gtest/gtest.h>

#include <fstream>
#include <limits>
#include <numbers>
#include <random>
#include <regex>
#include <set>
#include <string>

#include "sqpose/core/protocol/arm_protocol.hpp"

namespace sqpose::protocol {
namespace {

constexpr double kDeg = std::numbers::pi / 180.0;

std::string hex(const CanFrame& f) {
  char b[64];
  std::snprintf(b, sizeof b, "%03x %02x %02x %02x %02x %02x %02x %02x %02x", f.id, f.data[0], f.data[1],
                f.data[2], f.data[3], f.data[4], f.data[5], f.data[6], f.data[7]);
  return b;
}

CanFrame frame_of(std::uint16_t id, std::array<std::uint8_t, 8> d) { return CanFrame{id, 8, d}; }

/// The documented vectors, as the codec produces them from their meaning.
std::vector<CanFrame> vector_frames() {
  const MessageIds ids;
  std::vector<CanFrame> v;
  v.push_back(encode(ids, PoseRequest{7, Command::locate, 0, FrameSel::robot_base, SelectMode::nearest, 1500}, 1));
  v.push_back(encode(ids, Alive{ArmState::idle, true, false}, 2));
  v.push_back(encode(ids, StatusMsg{0, 7, RequestState::accepted, ModuleState::ready, 0, 0, 0, 0}, 5));
  ObjectResult o;
  o.position = Vec3d(0.15225, -0.040, 0.6125);
  o.rpy = Vec3d(0, -12.5 * kDeg, 90 * kDeg);
  o.semi_axes = Vec3d(0.035, 0.035, 0.060);
  o.e1 = 0.10;
  o.e2 = 1.00;
  o.fit_rms = 0.0012;
  o.objects_seen = 3;
  o.points_used = 1234;
  const std::uint8_t c[4] = {5, 5, 5, 5};
  for (const CanFrame& f : encode_result(ids, o, 3, c)) v.push_back(f);
  v.push_back(encode(ids, StatusMsg{3, 7, RequestState::result_ready, ModuleState::ready, 0, 175, 0, 12}, 6));
  v.push_back(encode(ids, PoseRequest{8, Command::track, 2, FrameSel::camera, SelectMode::largest, 0}, 2));
  v.push_back(encode(ids, PoseRequest{9, Command::cancel, 0, FrameSel::camera, SelectMode::nearest, 0}, 3));
  v.push_back(encode(ids, StatusMsg{0, 8, RequestState::cancelled, ModuleState::degraded, fault::controller_lost, 0, 0, 0}, 7));
  v.push_back(encode(MessageIds{0x300}, PoseRequest{7, Command::locate, 0, FrameSel::robot_base, SelectMode::nearest, 1500}, 1));
  return v;
}

TEST(Crc, CatalogueCheckValue) {
  const char* s = "123456789";
  EXPECT_EQ(crc8_sae_j1850({reinterpret_cast<const std::uint8_t*>(s), 9}), 0x4B);
  EXPECT_EQ(crc8_sae_j1850({}), 0x00);  // init 0xFF xor out 0xFF
}

TEST(Vectors, CodecProducesTheDocumentedBytes) {
  const std::vector<std::string> want = {
      "680 ad 01 07 01 00 01 dc 05", "681 a0 02 01 01 00 00 00 00", "688 50 05 07 01 01 00 00 00",
      "689 f1 35 61 02 60 ff 92 09", "68a 23 35 00 00 1e fb 28 23", "68b 49 35 5e 01 5e 01 58 02",
      "68c 7f 35 0a 64 0c 03 d2 04", "688 3e 36 07 05 01 af 00 0c", "680 16 02 08 02 02 04 00 00",
      "680 46 03 09 03 00 00 00 00", "688 1c 07 08 08 42 00 00 00", "300 63 01 07 01 00 01 dc 05"};
  const auto got = vector_frames();
  ASSERT_EQ(got.size(), want.size());
  for (std::size_t i = 0; i < want.size(); ++i) EXPECT_EQ(hex(got[i]), want[i]) << "vector " << i;
}

TEST(Vectors, TheDocumentListsExactlyTheTestedVectors) {
  std::ifstream in(std::string(SQPOSE_SOURCE_DIR) + "/docs/can-protocol.md");
  ASSERT_TRUE(in) << "docs/can-protocol.md missing";
  const std::regex row(R"(^\| ([0-9a-f]{3}) \| `([0-9a-f ]{23})` \|)");
  std::vector<std::string> doc;
  std::string line;
  while (std::getline(in, line)) {
    std::smatch m;
    if (std::regex_search(line, m, row)) doc.push_back(m[1].str() + " " + m[2].str());
  }
  std::vector<std::string> ours;
  for (const CanFrame& f : vector_frames()) ours.push_back(hex(f));
  EXPECT_EQ(doc, ours);
}

TEST(Vectors, DecodeReadsTheDocumentedMeaning) {
  const MessageIds ids;
  auto r = decode(ids, frame_of(0x680, {0xad, 0x01, 0x07, 0x01, 0x00, 0x01, 0xdc, 0x05}));
  ASSERT_TRUE(r);
  EXPECT_EQ(r->kind, Kind::request);
  EXPECT_EQ(r->counter, 1);
  EXPECT_EQ(r->request.request_id, 7);
  EXPECT_EQ(r->request.command, Command::locate);
  EXPECT_EQ(r->request.frame, FrameSel::robot_base);
  EXPECT_EQ(r->request.timeout_ms, 1500);
  auto p = decode(ids, frame_of(0x689, {0xf1, 0x35, 0x61, 0x02, 0x60, 0xff, 0x92, 0x09}));
  ASSERT_TRUE(p);
  EXPECT_EQ(p->tag, 3);
  EXPECT_DOUBLE_EQ(p->result.position.x(), 0.15225);
  EXPECT_DOUBLE_EQ(p->result.position.y(), -0.040);
  EXPECT_DOUBLE_EQ(p->result.position.z(), 0.6125);
  auto s = decode(ids, frame_of(0x688, {0x1c, 0x07, 0x08, 0x08, 0x42, 0x00, 0x00, 0x00}));
  ASSERT_TRUE(s);
  EXPECT_EQ(s->status.state, RequestState::cancelled);
  EXPECT_EQ(s->status.module, ModuleState::degraded);
  EXPECT_EQ(s->status.faults, fault::controller_lost);
  EXPECT_EQ(s->status.result_tag, 0);
}

TEST(Codec, ResultRoundTripsWithinQuantisation) {
  const MessageIds ids{0x120};
  std::mt19937 rng(3);
  std::uniform_real_distribution<double> u(-1, 1);
  for (int i = 0; i < 500; ++i) {
    ObjectResult o;
    o.position = Vec3d(u(rng), u(rng), u(rng)) * 3.0;
    o.rpy = Vec3d(u(rng) * 179 * kDeg, u(rng) * 89 * kDeg, u(rng) * 179 * kDeg);
    o.semi_axes = Vec3d(u(rng) + 1, u(rng) + 1, u(rng) + 1) * 0.1;
    o.e1 = u(rng) + 1.1;
    o.e2 = u(rng) + 1.1;
    o.fit_rms = (u(rng) + 1) * 0.01;
    o.objects_seen = static_cast<std::uint8_t>(i);
    o.points_used = static_cast<std::uint16_t>(i * 97);
    const std::uint8_t c[4] = {1, 2, 3, 4};
    ObjectResult back;
    for (const CanFrame& f : encode_result(ids, o, 9, c)) {
      auto m = decode(ids, f);
      ASSERT_TRUE(m);
      EXPECT_EQ(m->tag, 9);
      EXPECT_EQ(frame_crc(f.id, f.data), f.data[0]);
      if (m->kind == Kind::position) back.position = m->result.position;
      if (m->kind == Kind::orientation) back.rpy = m->result.rpy;
      if (m->kind == Kind::size) back.semi_axes = m->result.semi_axes;
      if (m->kind == Kind::shape) back = [&] { auto b = back; b.e1 = m->result.e1; b.e2 = m->result.e2;
        b.fit_rms = m->result.fit_rms; b.objects_seen = m->result.objects_seen; b.points_used = m->result.points_used; return b; }();
    }
    EXPECT_LE((back.position - o.position).cwiseAbs().maxCoeff(), 0.000125 + 1e-12);
    EXPECT_LE((back.rpy - o.rpy).cwiseAbs().maxCoeff(), 0.005 * kDeg + 1e-12);
    EXPECT_LE((back.semi_axes - o.semi_axes).cwiseAbs().maxCoeff(), 0.00005 + 1e-12);
    EXPECT_NEAR(back.e1, o.e1, 0.005 + 1e-12);
    EXPECT_NEAR(back.e2, o.e2, 0.005 + 1e-12);
    EXPECT_NEAR(back.fit_rms, o.fit_rms, 0.00005 + 1e-12);
    EXPECT_EQ(back.objects_seen, o.objects_seen);
    EXPECT_EQ(back.points_used, o.points_used);
  }
}

TEST(Codec, SaturatesAndNeverEncodesNaN) {
  const MessageIds ids;
  ObjectResult o;
  o.position = Vec3d(100.0, -100.0, std::nan(""));
  o.semi_axes = Vec3d(-1.0, 100.0, 0.0);
  o.e1 = 9.0;
  const std::uint8_t c[4] = {};
  const auto f = encode_result(ids, o, 1, c);
  auto p = decode(ids, f[0]);
  EXPECT_DOUBLE_EQ(p->result.position.x(), 32767 * 0.00025);
  EXPECT_DOUBLE_EQ(p->result.position.y(), -32768 * 0.00025);
  EXPECT_DOUBLE_EQ(p->result.position.z(), 0.0);
  auto s = decode(ids, f[2]);
  EXPECT_DOUBLE_EQ(s->result.semi_axes.x(), 0.0);
  EXPECT_DOUBLE_EQ(s->result.semi_axes.y(), 65535 * 0.0001);
  auto q = decode(ids, f[3]);
  EXPECT_DOUBLE_EQ(q->result.e1, 2.55);
}

TEST(Codec, RollPitchYawRoundTrip) {
  std::mt19937 rng(5);
  std::uniform_real_distribution<double> u(-1, 1);
  for (int i = 0; i < 200; ++i) {
    const Vec3d rpy(u(rng) * 3.1, u(rng) * 1.55, u(rng) * 3.1);
    const Mat3d R = matrix_from_rpy(rpy);
    EXPECT_LT((R * R.transpose() - Mat3d::Identity()).norm(), 1e-12);
    EXPECT_LT((rpy_from_matrix(R) - rpy).norm(), 1e-9);
  }
  // Gimbal lock: a different rpy, the same rotation.
  const Mat3d R = matrix_from_rpy(Vec3d(0.3, std::numbers::pi / 2, 0.2));
  EXPECT_LT((matrix_from_rpy(rpy_from_matrix(R)) - R).norm(), 1e-9);
}

TEST(Codec, BaseIdValidation) {
  EXPECT_TRUE(MessageIds{0x680}.validate().ok());
  EXPECT_TRUE(MessageIds{0x7F0}.validate().ok());
  EXPECT_FALSE(MessageIds{0x681}.validate().ok());
  EXPECT_FALSE(MessageIds{0x800}.validate().ok());
  EXPECT_FALSE(MessageIds{0x000}.validate().ok());
}

TEST(Codec, RequestValidation) {
  EXPECT_TRUE(validate(PoseRequest{1, Command::locate, 0, {}, {}, 0}, 8).ok());
  EXPECT_FALSE(validate(PoseRequest{0, Command::locate, 0, {}, {}, 0}, 8).ok());
  EXPECT_FALSE(validate(PoseRequest{1, Command::none, 0, {}, {}, 0}, 8).ok());
  EXPECT_FALSE(validate(PoseRequest{1, static_cast<Command>(6), 0, {}, {}, 0}, 8).ok());
  EXPECT_FALSE(validate(PoseRequest{1, Command::locate, 9, {}, {}, 0}, 8).ok());
  EXPECT_FALSE(validate(PoseRequest{1, Command::learn, 0, {}, {}, 0}, 8).ok());
  EXPECT_TRUE(validate(PoseRequest{1, Command::learn, 8, {}, {}, 0}, 8).ok());
  EXPECT_FALSE(validate(PoseRequest{1, Command::track, 0, {}, static_cast<SelectMode>(3), 0}, 8).ok());
  EXPECT_TRUE(validate(PoseRequest{1, Command::cancel, 200, {}, {}, 0}, 8).ok());  // class unused
}


TEST(Scales, ConfidenceFallsLinearlyWithTheFitRmsToZeroAt10mm) {
  EXPECT_EQ(confidence_from_fit_rms(0.0), 1.0);
  EXPECT_NEAR(confidence_from_fit_rms(0.0025), 0.75, 1e-12);
  EXPECT_EQ(confidence_from_fit_rms(0.010), 0.0);
  EXPECT_EQ(confidence_from_fit_rms(0.5), 0.0);
  EXPECT_EQ(confidence_from_fit_rms(-0.001), 1.0);
  // PM_Status carries it in steps of 0.5 %, rounded (the documented commit: 87.5 %).
  EXPECT_EQ(encode_confidence(0.875), 175);
  EXPECT_EQ(encode_confidence(0.0), 0);
  EXPECT_EQ(encode_confidence(1.0), kConfidenceFull);
  EXPECT_EQ(encode_confidence(0.0024), 0);
  EXPECT_EQ(encode_confidence(0.0026), 1);
  EXPECT_EQ(encode_confidence(7.0), kConfidenceFull);
  EXPECT_EQ(encode_confidence(-1.0), 0);
  EXPECT_EQ(encode_confidence(std::numeric_limits<double>::quiet_NaN()), 0);
}

TEST(Scales, ResultAgeCountsWhole4msUnitsAndSaturates) {
  constexpr std::int64_t ms = 1'000'000;
  EXPECT_EQ(encode_result_age(48 * ms), 12);  // the documented commit
  EXPECT_EQ(encode_result_age(0), 0);
  EXPECT_EQ(encode_result_age(4 * ms - 1), 0);
  EXPECT_EQ(encode_result_age(4 * ms), 1);
  EXPECT_EQ(encode_result_age(-3 * ms), 0);
  EXPECT_EQ(encode_result_age(1019 * ms), 254);
  EXPECT_EQ(encode_result_age(1020 * ms), 255);
  EXPECT_EQ(encode_result_age(60'000 * ms), 255);
}

TEST(Scales, ResultTagsRunOneToFifteenAndNeverZero) {
  EXPECT_EQ(next_result_tag(0), 1);
  std::uint8_t tag = 0;
  for (int i = 1; i <= 40; ++i) {
    tag = next_result_tag(tag);
    EXPECT_EQ(tag, (i - 1) % kMaxResultTag + 1);
  }
}

TEST(Scales, EachSideFiltersThePeersHalfOfTheBlock) {
  const MessageIds ids;
  const auto pm_receives = [&](std::uint16_t id) { return (id & kHalfBlockMask) == ids.base; };
  const auto ac_receives = [&](std::uint16_t id) { return (id & kHalfBlockMask) == ids.id(Offset::status); };
  for (Offset o : {Offset::request, Offset::alive}) {
    EXPECT_TRUE(pm_receives(ids.id(o)));
    EXPECT_FALSE(ac_receives(ids.id(o)));
  }
  for (Offset o : {Offset::status, Offset::position, Offset::orientation, Offset::size, Offset::shape}) {
    EXPECT_FALSE(pm_receives(ids.id(o)));
    EXPECT_TRUE(ac_receives(ids.id(o)));
  }
  EXPECT_FALSE(pm_receives(static_cast<std::uint16_t>(ids.base + 16)));
  EXPECT_FALSE(ac_receives(static_cast<std::uint16_t>(ids.base - 8)));
}
TEST(Counter, AcceptanceRule) {
  CounterCheck c;
  using V = CounterCheck::Verdict;
  EXPECT_EQ(c.check(9), V::accepted);  // first: syncs
  EXPECT_EQ(c.check(10), V::accepted);
  EXPECT_EQ(c.check(10), V::duplicate);
  EXPECT_EQ(c.check(13), V::accepted_with_loss);
  EXPECT_EQ(c.last_lost(), 2);
  EXPECT_EQ(c.check(14), V::accepted);
  EXPECT_EQ(c.check(2), V::sequence);   // +4
  EXPECT_EQ(c.check(3), V::accepted);   // follows the jump: re-synchronised
  EXPECT_EQ(c.check(1), V::sequence);   // backwards (stale)
  EXPECT_EQ(c.check(1), V::duplicate);
  EXPECT_EQ(c.check(2), V::accepted);
  EXPECT_EQ(c.check(15), V::sequence);  // wrap backwards
  EXPECT_EQ(c.check(0), V::accepted);   // 15 -> 0 is +1
}

TEST(Counter, TransmitCountersWrapPerIdentifierAndPeekUsesNone) {
  TxCounters tx;
  for (int i = 0; i < 20; ++i) EXPECT_EQ(tx.next(Offset::status), i % 16);
  EXPECT_EQ(tx.peek(Offset::position), 0);  // another identifier: its own counter
  EXPECT_EQ(tx.peek(Offset::status), 4);
  EXPECT_EQ(tx.peek(Offset::status), 4) << "peek() does not use the counter";
  tx.advance(Offset::status);
  EXPECT_EQ(tx.next(Offset::status), 5);
  for (int i = 0; i < 300; ++i) tx.advance(Offset::size);
  EXPECT_EQ(tx.peek(Offset::size), 300 % 16);
}

TEST(Receiver, RejectsAndCountsEachFaultOnce) {
  const MessageIds ids;
  Receiver pm(ids, Receiver::Side::module);
  TxCounters tx;
  const PoseRequest req{5, Command::locate, 0, FrameSel::camera, SelectMode::nearest, 0};
  CanFrame good = encode(ids, req, tx.next(Offset::request));
  EXPECT_TRUE(pm.accept(good).ok());
  EXPECT_EQ(pm.accept(good).reject, Reject::duplicate);  // the same frame again

  CanFrame corrupt = encode(ids, req, tx.next(Offset::request));
  corrupt.data[4] ^= 0x10;
  EXPECT_EQ(pm.accept(corrupt).reject, Reject::bad_crc);

  CanFrame wrong_id = encode(ids, req, tx.next(Offset::request));
  wrong_id.id = ids.id(Offset::alive);  // a request payload under the alive id
  EXPECT_EQ(pm.accept(wrong_id).reject, Reject::bad_crc);

  CanFrame short_frame = encode(ids, req, tx.next(Offset::request));
  short_frame.dlc = 7;
  EXPECT_EQ(pm.accept(short_frame).reject, Reject::bad_dlc);

  EXPECT_EQ(pm.accept(frame_of(0x123, {})).reject, Reject::foreign_id);
  EXPECT_EQ(pm.accept(frame_of(ids.base + 0x5, {})).reject, Reject::unexpected_id);
  EXPECT_EQ(pm.accept(encode(ids, StatusMsg{}, 0)).reject, Reject::unexpected_id);  // PM's own

  // Stale: a frame from earlier (counter behind) is a sequence error.
  CanFrame stale = encode(ids, req, 14);  // two behind the last accepted (0)
  EXPECT_EQ(pm.accept(stale).reject, Reject::sequence);

  const auto& s = pm.stats();
  EXPECT_EQ(s.accepted, 1u);
  EXPECT_EQ(s.duplicate, 1u);
  EXPECT_EQ(s.bad_crc, 2u);
  EXPECT_EQ(s.bad_dlc, 1u);
  EXPECT_EQ(s.foreign_id, 1u);
  EXPECT_EQ(s.unexpected_id, 2u);
  EXPECT_EQ(s.sequence, 1u);
  EXPECT_EQ(s.rejected(), 8u);
}

TEST(Receiver, CountersArePerIdentifier) {
  const MessageIds ids;
  Receiver pm(ids, Receiver::Side::module);
  EXPECT_TRUE(pm.accept(encode(ids, Alive{}, 4)).ok());
  EXPECT_TRUE(pm.accept(encode(ids, PoseRequest{1, Command::locate, 0, {}, {}, 0}, 4)).ok());
  EXPECT_TRUE(pm.accept(encode(ids, Alive{}, 5)).ok());
  pm.resync();
  EXPECT_TRUE(pm.accept(encode(ids, Alive{}, 12)).ok());  // after resync: any counter syncs
}

TEST(Fuzz, RandomFramesNeverCrashAndAreCountedOnce) {
  const MessageIds ids;
  Receiver pm(ids, Receiver::Side::module), ac(ids, Receiver::Side::controller);
  std::mt19937_64 rng(11);
  const int n = 200000;
  for (int i = 0; i < n; ++i) {
    CanFrame f;
    f.id = static_cast<std::uint16_t>((rng() & 1) ? ids.base + (rng() % 16) : rng() % 0x800);
    f.dlc = static_cast<std::uint8_t>((rng() % 4) ? 8 : rng() % 9);
    for (auto& b : f.data) b = static_cast<std::uint8_t>(rng());
    if (rng() % 4 == 0) f.data[0] = frame_crc(f.id, f.data);  // some pass the CRC
    (void)pm.accept(f);
    (void)ac.accept(f);
    (void)decode(ids, f);
  }
  EXPECT_EQ(pm.stats().accepted + pm.stats().rejected(), std::uint64_t(n));
  EXPECT_EQ(ac.stats().accepted + ac.stats().rejected(), std::uint64_t(n));
  EXPECT_GT(pm.stats().bad_crc, 0u);
  EXPECT_GT(pm.stats().accepted, 0u);
}

struct AssemblerTest : ::testing::Test {
  MessageIds ids;
  TxCounters tx;
  Receiver ac{ids, Receiver::Side::controller};
  ResultAssembler asmb;
  ObjectResult obj = [] {
    ObjectResult o;
    o.position = Vec3d(0.1, -0.2, 0.9);
    o.semi_axes = Vec3d(0.03, 0.04, 0.05);
    o.e1 = 0.3;
    o.e2 = 0.9;
    return o;
  }();
  std::array<CanFrame, 4> data(std::uint8_t tag) {
    const std::uint8_t c[4] = {tx.next(Offset::position), tx.next(Offset::orientation), tx.next(Offset::size),
                               tx.next(Offset::shape)};
    return encode_result(ids, obj, tag, c);
  }
  CanFrame commit(std::uint8_t tag) {
    return encode(ids, StatusMsg{tag, 1, RequestState::result_ready, ModuleState::ready, 0, 150, 0, 10},
                  tx.next(Offset::status));
  }
  bool feed(const CanFrame& f, std::int64_t t, CommittedResult& out) {
    auto o = ac.accept(f);
    return o.ok() && asmb.feed(o.message, t, out);
  }
};

TEST_F(AssemblerTest, CompleteTagCommits) {
  CommittedResult r;
  for (const CanFrame& f : data(4)) EXPECT_FALSE(feed(f, 1'000'000, r));
  ASSERT_TRUE(feed(commit(4), 2'000'000, r));
  EXPECT_EQ(r.tag, 4);
  EXPECT_NEAR(r.result.position.z(), 0.9, 1e-9);
  EXPECT_EQ(r.capture_ns, 2'000'000 - 40'000'000);
  EXPECT_EQ(asmb.committed(), 1u);
}

TEST_F(AssemblerTest, MissingPartOtherTagOrOldPartCommitsNothing) {
  CommittedResult r;
  auto d = data(5);
  for (int i = 0; i < 3; ++i) feed(d[static_cast<std::size_t>(i)], 0, r);  // shape frame lost
  EXPECT_FALSE(feed(commit(5), 0, r));
  auto d6 = data(6);
  auto d7 = data(7);
  feed(d6[0], 0, r);
  feed(d7[1], 0, r);
  feed(d7[2], 0, r);
  feed(d7[3], 0, r);
  EXPECT_FALSE(feed(commit(7), 0, r));  // position is tag 6
  for (const CanFrame& f : data(8)) feed(f, 0, r);
  EXPECT_FALSE(feed(commit(8), 21'000'000, r));  // 21 ms after the data
  for (const CanFrame& f : data(9)) feed(f, 0, r);
  EXPECT_FALSE(feed(commit(0), 0, r));  // a cyclic status commits nothing
  EXPECT_EQ(asmb.committed(), 0u);
  EXPECT_EQ(asmb.incomplete(), 3u);
}

TEST_F(AssemblerTest, CorruptedDataFrameBlocksTheCommit) {
  CommittedResult r;
  auto d = data(2);
  d[1].data[3] ^= 1;  // corrupt orientation: rejected by CRC, never reaches the assembler
  for (const CanFrame& f : d) feed(f, 0, r);
  EXPECT_FALSE(feed(commit(2), 0, r));
  EXPECT_EQ(ac.stats().bad_crc, 1u);
}

}  // namespace
}  // namespace sqpose::protocol
