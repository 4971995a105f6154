// SPDX-License-Identifier: BSD-3-Clause
// Kinect v1 protocol pieces: packet headers, the 11-bit format, the device clock, the
// GM/RB command exchange, the zero-plane block and the raw->metres tables.
#include "sqpose/hal/kinect_protocol.hpp"

#include <cmath>
#include <cstring>
#include <random>
#include <vector>

#include <gtest/gtest.h>

#include "sqpose/core/sensor/kinect_depth.hpp"
#include "sqpose/hal/depth_convert.hpp"

namespace sqpose::hal::kinect {
namespace {

TEST(KinectPacketHeader, RoundTripsAndRejectsBadMagic) {
  std::uint8_t buf[kPacketHeaderBytes];
  write_packet_header({0x75, 0xAB, 0x12345678}, buf);
  EXPECT_EQ(buf[0], 'R');
  EXPECT_EQ(buf[1], 'B');
  EXPECT_EQ(buf[8], 0x78);  // little-endian timestamp
  auto h = parse_packet_header(buf);
  ASSERT_TRUE(h.has_value());
  EXPECT_EQ(h->flag, 0x75);
  EXPECT_EQ(h->sequence, 0xAB);
  EXPECT_EQ(h->timestamp, 0x12345678u);
  buf[1] = 'X';
  EXPECT_FALSE(parse_packet_header(buf).has_value());
  EXPECT_FALSE(parse_packet_header(std::span(buf, 11)).has_value());
}

// libfreenect's unrolled 8-pixels-from-11-bytes form, as an independent reference.
void reference_unpack8(const std::uint8_t* b, std::uint16_t* p) {
  p[0] = static_cast<std::uint16_t>((b[0] << 3 | b[1] >> 5) & 0x7FF);
  p[1] = static_cast<std::uint16_t>((b[1] << 6 | b[2] >> 2) & 0x7FF);
  p[2] = static_cast<std::uint16_t>((b[2] << 9 | b[3] << 1 | b[4] >> 7) & 0x7FF);
  p[3] = static_cast<std::uint16_t>((b[4] << 4 | b[5] >> 4) & 0x7FF);
  p[4] = static_cast<std::uint16_t>((b[5] << 7 | b[6] >> 1) & 0x7FF);
  p[5] = static_cast<std::uint16_t>((b[6] << 10 | b[7] << 2 | b[8] >> 6) & 0x7FF);
  p[6] = static_cast<std::uint16_t>((b[8] << 5 | b[9] >> 3) & 0x7FF);
  p[7] = static_cast<std::uint16_t>((b[9] << 8 | b[10]) & 0x7FF);
}

TEST(Kinect11Bit, UnpackMatchesTheReferenceOnRandomBytes) {
  std::mt19937 rng(7);
  std::vector<std::uint8_t> packed(11 * 64);
  for (auto& b : packed) b = static_cast<std::uint8_t>(rng());
  std::vector<std::uint16_t> got(8 * 64), want(8 * 64);
  unpack_11bit(packed, got);
  for (std::size_t g = 0; g < 64; ++g) reference_unpack8(&packed[11 * g], &want[8 * g]);
  EXPECT_EQ(got, want);
}

TEST(Kinect11Bit, PackUnpackRoundTripAndAllOnesIsInvalid) {
  std::vector<std::uint16_t> v(capacity::kDepthPixels);
  for (std::size_t i = 0; i < v.size(); ++i) v[i] = static_cast<std::uint16_t>((i * 2654435761u) & 0x7FF);
  std::vector<std::uint8_t> packed(kDepthPackedBytes);
  pack_11bit(v, packed);
  std::vector<std::uint16_t> back(v.size());
  unpack_11bit(packed, back);
  EXPECT_EQ(back, v);
  std::fill(packed.begin(), packed.end(), 0xFF);
  unpack_11bit(packed, back);
  for (std::uint16_t p : back) ASSERT_EQ(p, kRawDepthInvalid);
}

TEST(KinectClock, UnwrapsAcrossTheWrap) {
  TickUnwrapper u;
  EXPECT_EQ(u.unwrap(0xFFFFFF00u), 0xFFFFFF00u);
  EXPECT_EQ(u.unwrap(0x00000100u), 0x100000100ull);
  EXPECT_EQ(u.unwrap(0x00000200u), 0x100000200ull);
}

TEST(KinectClock, CountsWholeMissingFrames) {
  EXPECT_EQ(frames_missing(kDepthFramePeriodTicks), 0u);
  EXPECT_EQ(frames_missing(2 * kDepthFramePeriodTicks), 1u);    // one dropped
  EXPECT_EQ(frames_missing(2 * kDepthFramePeriodTicks + 1000), 1u);
  EXPECT_EQ(frames_missing(5 * kDepthFramePeriodTicks), 4u);
  EXPECT_EQ(frames_missing(0), 0u);
}

TEST(KinectCommand, BuildsGmHeaderAndLittleEndianPayload) {
  std::uint8_t out[64];
  const std::uint16_t payload[] = {0x0105, 0x0000};
  auto n = build_command(Opcode::write_register, 7, payload, out);
  ASSERT_TRUE(n.has_value());
  EXPECT_EQ(*n, 12u);
  const std::uint8_t want[] = {'G', 'M', 2, 0, 0x03, 0, 7, 0, 0x05, 0x01, 0, 0};
  EXPECT_EQ(0, std::memcmp(out, want, sizeof want));
  std::vector<std::uint16_t> huge(600);
  std::vector<std::uint8_t> big(2000);
  EXPECT_EQ(build_command(Opcode::write_register, 1, huge, big).error().code,
            Errc::capacity_exceeded);
}

TEST(KinectCommand, ReplyIsCheckedAgainstItsCommand) {
  const std::uint8_t good[] = {'R', 'B', 1, 0, 0x03, 0, 7, 0, 0xAA, 0xBB};
  auto p = parse_reply(good, Opcode::write_register, 7);
  ASSERT_TRUE(p.has_value());
  ASSERT_EQ(p->size(), 2u);
  EXPECT_EQ((*p)[0], 0xAA);
  EXPECT_FALSE(parse_reply(good, Opcode::write_register, 8).has_value());   // tag
  EXPECT_FALSE(parse_reply(good, Opcode::read_register, 7).has_value());    // cmd
  EXPECT_FALSE(parse_reply(std::span(good, 9), Opcode::write_register, 7).has_value());  // len
  std::uint8_t bad[sizeof good];
  std::memcpy(bad, good, sizeof good);
  bad[0] = 'G';
  EXPECT_FALSE(parse_reply(bad, Opcode::write_register, 7).has_value());
  EXPECT_FALSE(parse_reply(std::span(good, 4), Opcode::write_register, 7).has_value());
}

TEST(KinectCommand, AReplysTagIsReadFromAnyRbHeader) {
  const std::uint8_t reply[] = {'R', 'B', 1, 0, 0x03, 0, 0x34, 0x12, 0xAA, 0xBB};
  ASSERT_TRUE(reply_tag(reply).has_value());
  EXPECT_EQ(*reply_tag(reply), 0x1234);
  EXPECT_EQ(*reply_tag(std::span(reply, 8)), 0x1234);  // the header alone will do
  EXPECT_FALSE(reply_tag(std::span(reply, 7)).has_value());
  EXPECT_FALSE(reply_tag({}).has_value());  // an empty poll: not ready
  std::uint8_t gm[sizeof reply];
  std::memcpy(gm, reply, sizeof reply);
  gm[0] = 'G';
  gm[1] = 'M';
  EXPECT_FALSE(reply_tag(gm).has_value());
}

TEST(KinectCommand, DepthStartWritesTheDocumentedSequence) {
  // Order matters to the firmware: stop, format, resolution, rate, start, mirror.
  ASSERT_EQ(std::size(kDepthStartSequence), 7u);
  EXPECT_EQ(kDepthStartSequence[0].reg, reg::kProjectorCycle);
  EXPECT_EQ(kDepthStartSequence[2].reg, reg::kDepthFormat);
  EXPECT_EQ(kDepthStartSequence[2].value, 3);  // 11-bit packed
  EXPECT_EQ(kDepthStartSequence[5].reg, reg::kDepthStream);
  EXPECT_EQ(kDepthStartSequence[5].value, 2);
}

std::vector<std::uint8_t> fixed_params_with(float emitter, float rcmos, float ref_dist, float pix) {
  std::vector<std::uint8_t> p(322, 0);
  const float f[] = {emitter, rcmos, ref_dist, pix};
  std::memcpy(&p[kFixedParamsZeroPlaneOffset], f, sizeof f);  // host is little-endian here
  return p;
}

TEST(KinectZeroPlane, ParsesTheFloatsAtOffset94) {
  auto z = parse_zero_plane(fixed_params_with(7.5f, 2.4f, 120.0f, 0.1042f));
  ASSERT_TRUE(z.has_value());
  EXPECT_FLOAT_EQ(z->dcmos_emitter_distance, 7.5f);
  EXPECT_FLOAT_EQ(z->reference_distance, 120.0f);
  EXPECT_FLOAT_EQ(z->reference_pixel_size, 0.1042f);
  EXPECT_EQ(parse_zero_plane(std::vector<std::uint8_t>(100)).error().code, Errc::invalid_argument);
}

TEST(DepthConvert, FallbackIsMonotonicInRangeAndMarksInvalid) {
  const DepthCalibration c = fallback_calibration();
  EXPECT_EQ(c.origin, DepthCalibration::Origin::fallback);
  EXPECT_TRUE(std::isnan(c.to_metres(kRawDepthInvalid)));
  EXPECT_NEAR(c.to_metres(800), 1.20f, 0.02f);  // openkinect.org: raw 800 ~ 1.2 m
  float prev = 0;
  int valid = 0;
  for (std::uint16_t raw = 0; raw < kRawDepthInvalid; ++raw) {
    const float z = c.to_metres(raw);
    if (std::isnan(z)) continue;
    ++valid;
    EXPECT_GT(z, prev) << raw;
    EXPECT_LE(z, kMaxDepthMetres);
    prev = z;
  }
  EXPECT_GT(valid, 1000);
  EXPECT_TRUE(std::isnan(c.to_metres(1100)));  // past the tangent's pole
  EXPECT_GT(c.intrinsics.fx, 500.0f);
}

TEST(DepthConvert, TheFallbackTableIsCoresKinectModel) {
  // One Kinect model in the product: the HAL's fallback table and the scene's conversion
  // of raw frames (core/sensor/kinect_depth.hpp) give the same bits for every raw value.
  const DepthCalibration c = fallback_calibration();
  for (std::size_t raw = 0; raw < kRawDepthValues; ++raw) {
    const float core_m = sqpose::kinect::fallback_depth_m(static_cast<std::uint16_t>(raw));
    if (std::isnan(core_m)) {
      EXPECT_TRUE(std::isnan(c.metres[raw])) << raw;
    } else {
      EXPECT_EQ(c.metres[raw], core_m) << raw;
      EXPECT_EQ(sqpose::kinect::fallback_depth_table()[raw], core_m) << raw;
    }
  }
  EXPECT_NEAR(sqpose::kinect::fallback_depth_m(700), 0.1236 * std::tan(700 / 2842.5 + 1.1863), 1e-6);
}

TEST(DepthConvert, DeviceTableAgreesWithTheFallbackToAFewCentimetres) {
  ZeroPlane z{7.5f, 2.4f, 120.0f, 0.1042f, 200};  // commonly quoted values (illustrative)
  auto c = device_calibration(z);
  ASSERT_TRUE(c.has_value());
  EXPECT_EQ(c->origin, DepthCalibration::Origin::device);
  EXPECT_NEAR(c->to_metres(800), 1.19f, 0.02f);
  EXPECT_NEAR(c->intrinsics.fx, 575.8f, 0.5f);
  const DepthCalibration fb = fallback_calibration();
  for (std::uint16_t raw = 450; raw <= 950; raw += 50) {
    EXPECT_NEAR(c->to_metres(raw), fb.to_metres(raw), 0.05f * fb.to_metres(raw)) << raw;
  }
  EXPECT_TRUE(std::isnan(c->to_metres(kRawDepthInvalid)));
}

TEST(DepthConvert, GarbledConstantsAreRefused) {
  EXPECT_FALSE(device_calibration({0, 0, 0, 0, 0}).has_value());
  EXPECT_FALSE(device_calibration({7.5f, 2.4f, NAN, 0.1042f, 200}).has_value());
  EXPECT_FALSE(device_calibration({7.5f, 2.4f, 120.0f, -1.0f, 200}).has_value());
}

}  // namespace
}  // namespace sqpose::hal::kinect
