// SPDX-License-Identifier: BSD-3-Clause
// The `sqpose` commands through their entry point: one JSON object on success, one
// stderr line and a non-zero exit on failure.
#include "commands.hpp"

#include <gtest/gtest.h>

#include <cmath>
#include <unistd.h>

#include <cstdlib>
#include <filesystem>
#include <fstream>
#include <memory>
#include <sstream>
#include <string>
#include <vector>

#include "sqpose/core/fit/superquadric_fit.hpp"
#include "sqpose/io/cloud_io.hpp"
#include "sqpose/synth/sample.hpp"
#include "status_assert.hpp"

namespace sqpose::cli {
namespace {

namespace fs = std::filesystem;

struct CliRun {
  int code;
  std::string out, err;
};

CliRun run_cli(std::vector<std::string> args) {
  args.insert(args.begin(), "sqpose");
  std::vector<const char*> argv;
  for (const auto& a : args) argv.push_back(a.c_str());
  std::ostringstream out, err;
  const int code = run(static_cast<int>(argv.size()), argv.data(), out, err);
  return {code, out.str(), err.str()};
}

int lines(const std::string& s) {
  int n = 0;
  for (char c : s) n += c == '\n';
  return n;
}

class CliTest : public ::testing::Test {
 protected:
  void SetUp() override {
    dir_ = fs::temp_directory_path() / ("sqpose_cli_test_" + std::to_string(::getpid()));
    fs::create_directories(dir_);
  }
  void TearDown() override { fs::remove_all(dir_); }
  std::string path(const char* name) const { return (dir_ / name).string(); }
  fs::path dir_;
};

TEST_F(CliTest, FitPrintsOneJsonObjectWithEveryField) {
  const auto sample = synth::demo_sample();
  io::Cloud c;
  c.points = sample.points;
  c.width = static_cast<std::uint32_t>(c.points.size());
  ASSERT_TRUE(test::is_ok(io::write_pcd(path("demo.pcd"), c, "binary")));
  for (const char* method : {"multiscale", "paper", "classic"}) {
    const CliRun r = run_cli({"fit", path("demo.pcd"), "--method", method, "--surface-out", path("s.ply")});
    ASSERT_EQ(r.code, 0) << r.err;
    EXPECT_EQ(lines(r.out), 1);
    EXPECT_EQ(r.out.front(), '{');
    for (const char* key : {"\"shape\":{\"a\":[", "\"epsilon\":[", "\"pose\":{\"position\":[",
                            "\"rotation\":[[", "\"fit\":{", "\"error\":", "\"points_in\":",
                            "\"points_used\":", "\"scales_used\":", "\"iterations\":", "\"time_ms\":"})
      EXPECT_NE(r.out.find(key), std::string::npos) << key << " in " << r.out;
    EXPECT_NE(r.out.find(std::string("\"method\":\"") + method + "\""), std::string::npos);
    EXPECT_EQ(r.out.find("nan"), std::string::npos);
    EXPECT_NE(r.out.find("\"points_in\":" + std::to_string(sample.points.size())), std::string::npos);
    auto surface = io::read_ply(path("s.ply"));
    ASSERT_TRUE(surface) << test::text(surface.error());
    EXPECT_EQ(surface->points.size(), 64u * 128u);
  }
}

TEST_F(CliTest, DefaultMethodIsViewAndOptionsApply) {
  const auto sample = synth::demo_sample();
  ASSERT_TRUE(test::is_ok(io::write_ply(path("demo.ply"), sample.points)));
  const CliRun a = run_cli({"fit", path("demo.ply")});
  ASSERT_EQ(a.code, 0) << a.err;
  EXPECT_NE(a.out.find("\"method\":\"view\""), std::string::npos);
  // The default is view_options() itself, every ingredient of it (the CLI once copied
  // four of its fields by hand and missed two): its semi-axes, as the library fits them.
  {
    auto points = io::read_ply(path("demo.ply"));
    ASSERT_TRUE(points) << test::text(points.error());
    auto ws = std::make_unique<FitWorkspace>();
    auto lib = fit_multiscale(points->points, view_options(), *ws);
    ASSERT_TRUE(lib);
    const std::size_t at = a.out.find("\"a\":[") + 5;
    const double a1 = std::strtod(a.out.c_str() + at, nullptr);
    EXPECT_NEAR(a1, lib->superquadric.a[0], 1e-7 * lib->superquadric.a[0]) << a.out;
  }
  // Every method runs; the visual hull changes the result.
  for (const char* m : {"multiscale", "radial", "paper", "classic"}) {
    const CliRun r = run_cli({"fit", path("demo.ply"), "--method", m});
    ASSERT_EQ(r.code, 0) << m << ": " << r.err;
    EXPECT_NE(r.out.find(std::string("\"method\":\"") + m + "\""), std::string::npos) << r.out;
    if (std::string(m) == "multiscale") {
      EXPECT_NE(r.out.substr(0, r.out.find("\"fit\"")), a.out.substr(0, a.out.find("\"fit\"")));
    }
  }
  const CliRun b = run_cli({"fit", path("demo.ply"), "--scales", "1", "--smax", "0.01", "--smin", "0.01"});
  ASSERT_EQ(b.code, 0) << b.err;
  EXPECT_NE(b.out.find("\"scales_used\":1"), std::string::npos) << b.out;
  // --robust changes the fit (here: Solina's plain least squares instead of Cauchy).
  const CliRun c = run_cli({"fit", path("demo.ply"), "--robust", "0"});
  ASSERT_EQ(c.code, 0) << c.err;
  EXPECT_NE(c.out.substr(0, c.out.find("\"time_ms\"")), a.out.substr(0, a.out.find("\"time_ms\"")));
}

TEST_F(CliTest, BadInputExitsNonZeroWithOneLine) {
  std::ofstream(path("garbage.pcd")) << "this is not a point cloud\n";
  io::Cloud empty;
  ASSERT_TRUE(test::is_ok(io::write_pcd(path("empty.pcd"), empty, "ascii")));
  io::Cloud nan;
  nan.points.assign(100, Vec3f(NAN, NAN, NAN));
  nan.width = 100;
  ASSERT_TRUE(test::is_ok(io::write_pcd(path("nan.pcd"), nan, "binary")));
  io::Cloud few;
  few.points = {Vec3f(0, 0, 1), Vec3f(0.01f, 0, 1), Vec3f(0, 0.01f, 1)};
  few.width = 3;
  ASSERT_TRUE(test::is_ok(io::write_pcd(path("few.pcd"), few, "ascii")));
  for (const std::string& f : {path("missing.pcd"), path("garbage.pcd"), path("empty.pcd"),
                               path("nan.pcd"), path("few.pcd")}) {
    const CliRun r = run_cli({"fit", f});
    EXPECT_EQ(r.code, 1) << f;
    EXPECT_TRUE(r.out.empty()) << f;
    EXPECT_EQ(lines(r.err), 1) << f << ": " << r.err;
  }
}

TEST_F(CliTest, UsageErrorsExitTwo) {
  const auto sample = synth::demo_sample();
  ASSERT_TRUE(test::is_ok(io::write_ply(path("d.ply"), sample.points)));
  for (const std::vector<std::string>& args : std::vector<std::vector<std::string>>{
           {}, {"nonsense"}, {"fit"}, {"fit", path("d.ply"), "--method", "magic"},
           {"fit", path("d.ply"), "--smin", "-1"}, {"fit", path("d.ply"), "--scales", "0"},
           {"fit", path("d.ply"), "--smax", "0.001", "--smin", "0.01"},
           {"fit", path("d.ply"), "--tau"}, {"fit", path("d.ply"), "--bogus", "1"},
           {"fit", path("d.ply"), "--robust", "-1"}}) {
    const CliRun r = run_cli(args);
    EXPECT_EQ(r.code, 2) << (args.empty() ? "" : args[0]);
    EXPECT_TRUE(r.out.empty());
    EXPECT_FALSE(r.err.empty());
  }
}

TEST_F(CliTest, PlaneOptionRestsTheFitOnTheTableOrRefusesAWrongPlane) {
  const auto sample = synth::demo_sample();
  ASSERT_TRUE(test::is_ok(io::write_ply(path("d.ply"), sample.points)));
  char table[160];
  std::snprintf(table, sizeof table, "%.9g,%.9g,%.9g,%.9g", sample.table.n.x(), sample.table.n.y(),
                sample.table.n.z(), sample.table.d);
  const CliRun with = run_cli({"fit", path("d.ply"), "--plane", table});
  ASSERT_EQ(with.code, 0) << with.err;
  const CliRun without = run_cli({"fit", path("d.ply")});
  ASSERT_EQ(without.code, 0) << without.err;
  EXPECT_NE(with.out.substr(0, with.out.find("\"time_ms\"")), without.out.substr(0, without.out.find("\"time_ms\"")));
  // A plane half a metre off is not under the object: exit 1, one line.
  char off[160];
  std::snprintf(off, sizeof off, "%.9g,%.9g,%.9g,%.9g", sample.table.n.x(), sample.table.n.y(),
                sample.table.n.z(), sample.table.d + 0.5);
  const CliRun wrong = run_cli({"fit", path("d.ply"), "--plane", off});
  EXPECT_EQ(wrong.code, 1);
  EXPECT_EQ(lines(wrong.err), 1) << wrong.err;
  EXPECT_NE(wrong.err.find("support plane"), std::string::npos) << wrong.err;
  for (const char* bad : {"1,2,3", "0,0,0,1", "a,b,c,d", "1,2,3,4,5", "1,2,3,", ",1,2,3"}) {
    const CliRun r = run_cli({"fit", path("d.ply"), "--plane", bad});
    EXPECT_EQ(r.code, 2) << bad;
    EXPECT_TRUE(r.out.empty()) << bad;
  }
}

TEST_F(CliTest, DemoPrintsTruthResultAndErrors) {
  const CliRun r = run_cli({"demo"});
  ASSERT_EQ(r.code, 0) << r.err;
  EXPECT_EQ(lines(r.out), 1);
  for (const char* key : {"\"truth\":", "\"result\":", "\"errors\":", "\"centroid_mm\":", "\"volume_iou\":"})
    EXPECT_NE(r.out.find(key), std::string::npos) << key;
}

TEST_F(CliTest, SynthWritesACloudThatFits) {
  const CliRun s = run_cli({"synth", path("o.pcd"), "--seed", "5"});
  ASSERT_EQ(s.code, 0) << s.err;
  auto c = io::read_pcd(path("o.pcd"));
  ASSERT_TRUE(c) << test::text(c.error());
  EXPECT_NE(s.out.find("\"points\":" + std::to_string(c->points.size())), std::string::npos);
  const CliRun f = run_cli({"fit", path("o.pcd")});
  EXPECT_EQ(f.code, 0) << f.err;
}

}  // namespace
}  // namespace sqpose::cli
