// SPDX-License-Identifier: BSD-3-Clause
// sqpose-can: candump decoding with commit assembly, option parsing, and a real request
// against the daemon on the simulated bus (the tool plays the arm).
#include <gtest/gtest.h>

#include <sstream>

#include "can_tool.hpp"
#include "sqpose/sim/sim_board.hpp"

namespace sqpose::can_tool {
namespace {

TEST(CanTool, DecodesCandumpOutputAndAssemblesTheCommit) {
  // The documented result in both candump formats; the orientation frame corrupted once.
  std::istringstream in(
      "  can0  689   [8]  F1 35 61 02 60 FF 92 09\n"
      "(1700000000.000100) can0 68A#2335001EFB2823\n"  // 7 bytes: refused
      "(1700000000.000200) can0 68A#2335 00001EFB2823\n"
      "(1700000000.000200) can0 68A#233500001EFB2823\n"
      "  can0  68B   [8]  49 35 5E 01 5E 01 58 02\n"
      "  can0  68C   [8]  7F 35 0A 64 0C 03 D2 04\n"
      "  can0  688   [8]  3E 36 07 05 01 AF 00 0C\n"
      "not a frame\n");
  std::ostringstream out;
  EXPECT_EQ(decode(in, protocol::MessageIds{}, out), 0);
  const std::string s = out.str();
  EXPECT_NE(s.find("689 [f1 35 61 02 60 ff 92 09] PM_ObjPosition ctr 5 tag 3 x 152.25 y -40.00 z 612.50 mm"),
            std::string::npos) << s;
  EXPECT_NE(s.find("68A dropped: bad DLC"), std::string::npos) << s;
  EXPECT_NE(s.find("PM_Status ctr 6 tag 3 id 7 RESULT_READY module READY faults - conf 87.5% class 0 age 48 ms"),
            std::string::npos) << s;
  EXPECT_NE(s.find("RESULT request 7 tag 3: position [152.2 -40.0 612.5] mm, rpy [0.00 -12.50 90.00] deg, "
                   "semi-axes [35.0 35.0 60.0] mm, e [0.10 1.00], rms 1.2 mm"),
            std::string::npos) << s;
  std::istringstream none("hello\n");
  EXPECT_EQ(decode(none, protocol::MessageIds{}, out), 1);
}

TEST(CanTool, ParsesOptions) {
  Options o;
  EXPECT_EQ(parse({"can0", "locate", "--base", "0x300", "--frame", "base", "--class", "2", "--timeout-ms", "900"}, o), "");
  EXPECT_EQ(o.ids.base, 0x300);
  EXPECT_EQ(o.frame, protocol::FrameSel::robot_base);
  EXPECT_EQ(o.target_class, 2);
  EXPECT_EQ(o.timeout_ms, 900);
  EXPECT_NE(parse({"can0", "dance"}, o), "");
  EXPECT_NE(parse({"can0", "locate", "--base", "0x301"}, o), "");
  Options fresh;
  EXPECT_NE(parse({"can0", "learn"}, fresh), "");
  EXPECT_NE(parse({"can0", "locate", "--frame"}, o), "");
}

TEST(CanTool, LocateAgainstTheSimulatedDaemon) {
  app::sim::SimBoard b;
  ASSERT_TRUE(b.start().ok());
  Options o;
  o.interface = "sim";
  o.action = "locate";
  o.frame = protocol::FrameSel::robot_base;
  o.request_id = 42;
  o.listen_ms = 1000;
  std::ostringstream out;
  const int rc = run(o, b.bus().b(), b.clock(), [&] {
    b.daemon().step();
    b.clock().advance_ms(1);
  }, out);
  const std::string s = out.str();
  EXPECT_EQ(rc, 0) << s;
  EXPECT_NE(s.find("TX 680"), std::string::npos) << s;
  EXPECT_NE(s.find("PM_Status ctr"), std::string::npos) << s;
  EXPECT_NE(s.find("id 42 ACCEPTED"), std::string::npos) << s;
  EXPECT_NE(s.find("RESULT request 42 tag 1:"), std::string::npos) << s;
  EXPECT_NE(s.find("request 42: RESULT_READY"), std::string::npos) << s;
}

TEST(CanTool, NoAnswerIsReported) {
  hal::MockCanBus bus;
  hal::ManualClock clock;
  Options o;
  o.action = "locate";
  o.listen_ms = 300;
  std::ostringstream out;
  EXPECT_EQ(run(o, bus.b(), clock, [&] { clock.advance_ms(1); }, out), 1);
  EXPECT_NE(out.str().find("no answer from the PM for request 1 (sent 4 times)"), std::string::npos) << out.str();
}

}  // namespace
}  // namespace sqpose::can_tool
