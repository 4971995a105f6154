// SPDX-License-Identifier: BSD-3-Clause
// GpiodGpio (libgpiod 1.6, GPIO uAPI v1) against gpio-sim, the kernel's GPIO simulator
// (built out of tree: Debian's kernel does not ship it). The guest's init makes one chip
// whose lines carry the reference board's names, in this order:
//   0 SQ_STATUS_LED  1 SQ_SENSOR_PWR_EN  2 SQ_ESTOP  3 SQ_CAPTURE_TRIG
// and exports the simulator's sysfs directory of that chip in SQPOSE_GPIO_SIM. Inputs are
// driven from "outside" by writing the simulated pull (pull-up / pull-down); outputs are
// read back from the simulated value. Lines are found by name, as on the board.
#include <time.h>

#include <chrono>
#include <cstdio>
#include <cstdlib>
#include <string>
#include <thread>
#include <vector>

#include <gtest/gtest.h>

#include "sqpose/board/board_description.hpp"
#include "sqpose/board/gpiod_gpio.hpp"

namespace sqpose::board {
namespace {

std::string sim_dir() {
  const char* d = std::getenv("SQPOSE_GPIO_SIM");
  return d ? d : "";
}

bool write_sim(int line, const char* attr, const char* value) {
  const std::string p = sim_dir() + "/sim_gpio" + std::to_string(line) + "/" + attr;
  std::FILE* f = std::fopen(p.c_str(), "w");
  if (!f) return false;
  const bool ok = std::fputs(value, f) >= 0;
  return std::fclose(f) == 0 && ok;
}

int read_sim_value(int line) {
  const std::string p = sim_dir() + "/sim_gpio" + std::to_string(line) + "/value";
  std::FILE* f = std::fopen(p.c_str(), "r");
  if (!f) return -1;
  int v = -1;
  if (std::fscanf(f, "%d", &v) != 1) v = -1;
  std::fclose(f);
  return v;
}

hal::MonoNs mono_now() {
  timespec ts{};
  clock_gettime(CLOCK_MONOTONIC, &ts);
  return hal::MonoNs{ts.tv_sec} * 1'000'000'000 + ts.tv_nsec;
}

void pause_ms(int ms) { std::this_thread::sleep_for(std::chrono::milliseconds(ms)); }

enum SimLine { kLed = 0, kPower = 1, kEstop = 2, kTrigger = 3 };

class GpioSim : public ::testing::Test {
 protected:
  void SetUp() override {
    ASSERT_FALSE(sim_dir().empty()) << "SQPOSE_GPIO_SIM not set: the guest's init sets up gpio-sim";
    // E-stop contact closed (run), trigger idle, before the lines are requested.
    ASSERT_TRUE(write_sim(kEstop, "pull", "pull-down"));
    ASSERT_TRUE(write_sim(kTrigger, "pull", "pull-down"));
    const Status s = gpio.open(reference_board());
    ASSERT_TRUE(s.ok()) << s.detail() << " " << (gpio.missing_line() ? gpio.missing_line() : "");
    estop = *gpio.line("SQ_ESTOP");
    trigger = *gpio.line("SQ_CAPTURE_TRIG");
    led = *gpio.line("SQ_STATUS_LED");
    power = *gpio.line("SQ_SENSOR_PWR_EN");
    // Requesting a line with a bias sets the simulator's pull: the e-stop's pull-up is
    // "pressed or broken wire" until the outside drives it again.
    ASSERT_TRUE(write_sim(kEstop, "pull", "pull-down"));
    ASSERT_TRUE(write_sim(kTrigger, "pull", "pull-down"));
    pause_ms(50);
    while (gpio.wait_event(50)) {
    }
  }
  GpiodGpio gpio;
  hal::GpioLine estop = 0, trigger = 0, led = 0, power = 0;
};

TEST_F(GpioSim, OutputsAreDrivenAndReadBack) {
  EXPECT_EQ(read_sim_value(kPower), 1);  // initial_active: the sensor is powered at open
  EXPECT_EQ(read_sim_value(kLed), 0);
  ASSERT_TRUE(gpio.set(led, true).ok());
  EXPECT_EQ(read_sim_value(kLed), 1);
  EXPECT_EQ(*gpio.get(led), true);
  ASSERT_TRUE(gpio.set(power, false).ok());
  EXPECT_EQ(read_sim_value(kPower), 0);
  ASSERT_TRUE(gpio.set(led, false).ok());
  EXPECT_EQ(read_sim_value(kLed), 0);
  EXPECT_EQ(gpio.set(estop, true).code(), Errc::invalid_argument);  // an input
}

TEST_F(GpioSim, EstopEdgesBothWaysWithKernelTimestamps) {
  EXPECT_EQ(*gpio.get(estop), false);
  const hal::MonoNs before = mono_now();
  ASSERT_TRUE(write_sim(kEstop, "pull", "pull-up"));  // pressed
  const hal::MonoNs after = mono_now();
  auto e = gpio.wait_event(2000);
  ASSERT_TRUE(e) << e.error().detail;
  EXPECT_EQ(e->line, estop);
  EXPECT_EQ(e->edge, hal::Edge::rising);
  EXPECT_TRUE(e->active);
  EXPECT_GE(e->timestamp_ns, before);  // the kernel's stamp, CLOCK_MONOTONIC
  EXPECT_LE(e->timestamp_ns, after);
  EXPECT_EQ(*gpio.get(estop), true);
  pause_ms(60);  // past the 20 ms debounce
  ASSERT_TRUE(write_sim(kEstop, "pull", "pull-down"));  // released
  e = gpio.wait_event(2000);
  ASSERT_TRUE(e);
  EXPECT_EQ(e->edge, hal::Edge::falling);
  EXPECT_FALSE(e->active);
  EXPECT_EQ(*gpio.get(estop), false);
  EXPECT_EQ(gpio.wait_event(100).error().code, Errc::timeout);
}

TEST_F(GpioSim, EstopBounceIsDroppedButTheLevelIsTrue) {
  pause_ms(60);
  ASSERT_TRUE(write_sim(kEstop, "pull", "pull-up"));
  ASSERT_TRUE(write_sim(kEstop, "pull", "pull-down"));  // microseconds later: a bounce
  ASSERT_TRUE(write_sim(kEstop, "pull", "pull-up"));
  std::vector<hal::GpioEvent> events;
  while (auto e = gpio.wait_event(300)) events.push_back(*e);
  // Three edges within microseconds. The kernel stamps each when its (simulated) interrupt
  // runs and may merge them; of what it delivers, an edge closer than the line's 20 ms to
  // the last accepted one is dropped and counted. Judged on the kernel's stamps, not on
  // how fast the emulated machine ran.
  ASSERT_GE(events.size(), 1u);
  EXPECT_LE(events.size() + gpio.debounced(), 3u);
  for (std::size_t i = 1; i < events.size(); ++i) {
    EXPECT_GE(events[i].timestamp_ns - events[i - 1].timestamp_ns, 20 * hal::kNsPerMs) << "event " << i;
  }
  for (const hal::GpioEvent& e : events) EXPECT_EQ(e.line, estop);
  EXPECT_EQ(*gpio.get(estop), true);  // the level is read, not inferred from edges
}

TEST_F(GpioSim, TriggerReportsRisingEdgesOnly) {
  ASSERT_TRUE(write_sim(kTrigger, "pull", "pull-up"));
  auto e = gpio.wait_event(2000);
  ASSERT_TRUE(e);
  EXPECT_EQ(e->line, trigger);
  EXPECT_EQ(e->edge, hal::Edge::rising);
  ASSERT_TRUE(write_sim(kTrigger, "pull", "pull-down"));
  EXPECT_EQ(gpio.wait_event(200).error().code, Errc::timeout);  // falling not asked for
  EXPECT_EQ(*gpio.get(trigger), false);
}

TEST(GpioSimBoard, MissingLineAndBusyLineFailCleanly) {
  static constexpr LineSpec kLines[] = {
      {"SQ_STATUS_LED", LineDirection::output, false, Bias::as_is, false, EdgeDetect::none, 0},
      {"NO_SUCH_LINE", LineDirection::input, false, Bias::as_is, false, EdgeDetect::none, 0},
  };
  static constexpr BoardDescription kBoard{"test", "sqpose-test", kLines, "vcan0", "/dev/null", nullptr};
  GpiodGpio g;
  const Status s = g.open(kBoard);
  EXPECT_EQ(s.code(), Errc::not_found);
  ASSERT_NE(g.missing_line(), nullptr);
  EXPECT_STREQ(g.missing_line(), "NO_SUCH_LINE");
  // Two consumers of the same lines: the second is refused, and nothing stays requested.
  GpiodGpio first, second;
  ASSERT_TRUE(first.open(reference_board()).ok());
  EXPECT_EQ(second.open(reference_board()).code(), Errc::busy);
  first.close();
  EXPECT_TRUE(second.open(reference_board()).ok());
}

}  // namespace
}  // namespace sqpose::board
