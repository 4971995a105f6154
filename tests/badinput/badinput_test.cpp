// SPDX-License-Identifier: BSD-3-Clause
// The product's edges fed bad input. The real binaries (`sqpose`, `sqposed`, `sqposed-sim`)
// run as child processes on files this test writes: truncated, oversized, NaN-filled,
// wrong-typed and adversarial files and arguments. Each case checks the exit code (1: unusable input,
// 2: bad usage), that stderr is exactly one line naming the problem, that nothing is
// printed on stdout, that an output file (--surface-out, --png-out, synth's OUT) is not
// left half-written (an existing one keeps its bytes, no temporary file remains), and
// that the child's peak memory (getrusage of the child) stays far below what the claimed
// sizes would need: readers check sizes before allocating.
#include <gtest/gtest.h>

#include <fcntl.h>
#include <poll.h>
#include <signal.h>
#include <sys/resource.h>
#include <sys/wait.h>
#include <unistd.h>

#include <array>
#include <chrono>
#include <cmath>
#include <cstdint>
#include <cstring>
#include <filesystem>
#include <fstream>
#include <iterator>
#include <limits>
#include <string>
#include <vector>

#include "sqpose/io/cloud_io.hpp"
#include "status_assert.hpp"

namespace {

namespace fs = std::filesystem;

struct Child {
  int exit_code = -1;  ///< -1 if killed by a signal
  int signal = 0;
  bool timed_out = false;
  std::string out, err;
  long max_rss_kb = 0;
};

/// Runs argv with a wall-clock limit, capturing stdout and stderr and the peak RSS.
Child run(const std::vector<std::string>& argv, int timeout_s = 120) {
  int out_pipe[2], err_pipe[2];
  EXPECT_EQ(pipe2(out_pipe, O_CLOEXEC), 0);
  EXPECT_EQ(pipe2(err_pipe, O_CLOEXEC), 0);
  const pid_t pid = fork();
  if (pid == 0) {
    dup2(out_pipe[1], 1);
    dup2(err_pipe[1], 2);
    const int devnull = open("/dev/null", O_RDONLY);
    dup2(devnull, 0);
    std::vector<char*> args;
    for (const std::string& a : argv) args.push_back(const_cast<char*>(a.c_str()));
    args.push_back(nullptr);
    execv(args[0], args.data());
    _exit(127);
  }
  close(out_pipe[1]);
  close(err_pipe[1]);
  Child r;
  const auto deadline = std::chrono::steady_clock::now() + std::chrono::seconds(timeout_s);
  std::array<pollfd, 2> fds{{{out_pipe[0], POLLIN, 0}, {err_pipe[0], POLLIN, 0}}};
  int open_fds = 2;
  char buf[4096];
  while (open_fds > 0) {
    const auto left = std::chrono::duration_cast<std::chrono::milliseconds>(deadline - std::chrono::steady_clock::now()).count();
    if (left <= 0) {
      r.timed_out = true;
      kill(pid, SIGKILL);
      break;
    }
    if (poll(fds.data(), fds.size(), static_cast<int>(left)) <= 0) continue;
    for (int k = 0; k < 2; ++k) {
      if (fds[k].fd < 0 || !(fds[k].revents & (POLLIN | POLLHUP | POLLERR))) continue;
      const ssize_t n = read(fds[k].fd, buf, sizeof buf);
      if (n <= 0) {
        close(fds[k].fd);
        fds[k].fd = -1;
        --open_fds;
      } else {
        (k == 0 ? r.out : r.err).append(buf, static_cast<std::size_t>(n));
      }
    }
  }
  for (auto& f : fds) {
    if (f.fd >= 0) close(f.fd);
  }
  int status = 0;
  rusage ru{};
  wait4(pid, &status, 0, &ru);
  r.max_rss_kb = ru.ru_maxrss;
  if (WIFEXITED(status)) r.exit_code = WEXITSTATUS(status);
  if (WIFSIGNALED(status)) r.signal = WTERMSIG(status);
  return r;
}

/// Far below any claimed size in these files (tens of GB) and above what the tools need
/// for the small real inputs here, under ASan too.
constexpr long kRssLimitKb = 400 * 1024;

std::string describe(const Child& r) {
  return "exit " + std::to_string(r.exit_code) + (r.signal ? " signal " + std::to_string(r.signal) : "") +
         (r.timed_out ? " (timed out)" : "") + ", rss " + std::to_string(r.max_rss_kb / 1024) + " MB\nstdout: " +
         r.out.substr(0, 300) + "\nstderr: " + r.err.substr(0, 600);
}

/// Exit `code`, nothing on stdout, one line on stderr that starts with `prefix` and
/// contains `needle`, bounded memory, no crash and no hang.
void expect_refusal(const Child& r, int code, const std::string& prefix, const std::string& needle = "") {
  EXPECT_FALSE(r.timed_out) << describe(r);
  EXPECT_EQ(r.signal, 0) << describe(r);
  EXPECT_EQ(r.exit_code, code) << describe(r);
  EXPECT_TRUE(r.out.empty()) << describe(r);
  ASSERT_FALSE(r.err.empty()) << describe(r);
  EXPECT_EQ(r.err.back(), '\n') << describe(r);
  EXPECT_EQ(r.err.find('\n'), r.err.size() - 1) << "more than one line:\n" << describe(r);
  EXPECT_EQ(r.err.rfind(prefix, 0), 0u) << describe(r);
  if (!needle.empty()) {
    EXPECT_NE(r.err.find(needle), std::string::npos) << "expected '" << needle << "'\n" << describe(r);
  }
  EXPECT_LT(r.max_rss_kb, kRssLimitKb) << describe(r);
}

std::string read_all(const fs::path& p) {
  std::ifstream in(p, std::ios::binary);
  return {std::istreambuf_iterator<char>(in), std::istreambuf_iterator<char>()};
}

void write_all(const fs::path& p, const std::string& bytes) {
  std::ofstream out(p, std::ios::binary);
  out << bytes;
}

class BadInput : public ::testing::Test {
 protected:
  void SetUp() override {
    std::string tmpl = (fs::temp_directory_path() / "sqpose-badinput-XXXXXX").string();
    ASSERT_NE(mkdtemp(tmpl.data()), nullptr);
    dir_ = tmpl;
  }
  void TearDown() override { fs::remove_all(dir_); }
  fs::path path(const std::string& name) const { return dir_ / name; }
  /// The files in the directory other than `keep`: leftovers (temporary files).
  std::vector<std::string> others(const std::vector<std::string>& keep) const {
    std::vector<std::string> out;
    for (const auto& e : fs::directory_iterator(dir_)) {
      const std::string n = e.path().filename().string();
      if (std::find(keep.begin(), keep.end(), n) == keep.end()) out.push_back(n);
    }
    return out;
  }
  /// A real cloud from the tool itself (a rendered object), as PCD.
  fs::path synth_cloud(const std::string& name) {
    const fs::path p = path(name);
    const Child r = run({SQPOSE_CLI, "synth", p.string(), "--seed", "3"});
    EXPECT_EQ(r.exit_code, 0) << describe(r);
    return p;
  }
  Child fit(const std::vector<std::string>& args) {
    std::vector<std::string> argv{SQPOSE_CLI, "fit"};
    argv.insert(argv.end(), args.begin(), args.end());
    return run(argv);
  }
  fs::path dir_;
};

const std::string kPcdHeader =
    "# .PCD v0.7\nVERSION 0.7\nFIELDS x y z\nSIZE 4 4 4\nTYPE F F F\nCOUNT 1 1 1\n";

// ---- sqpose fit ----

TEST_F(BadInput, FitRefusesMissingEmptyDirectoryAndDeviceFiles) {
  expect_refusal(fit({path("none.pcd").string()}), 1, "sqpose fit: ", "cannot open");
  write_all(path("empty.pcd"), "");
  expect_refusal(fit({path("empty.pcd").string()}), 1, "sqpose fit: ", "empty");
  fs::create_directory(path("dir.pcd"));
  expect_refusal(fit({path("dir.pcd").string()}), 1, "sqpose fit: ", "not a regular file");
  expect_refusal(fit({"/dev/zero"}), 1, "sqpose fit: ", "not a regular file");
}

TEST_F(BadInput, FitRefusesTruncatedFilesAtEveryCutAndLeavesTheSurfaceFileAlone) {
  const fs::path good = synth_cloud("good.pcd");
  const std::string bytes = read_all(good);
  ASSERT_GT(bytes.size(), 1000u);
  const fs::path surface = path("surface.ply");
  write_all(surface, "the previous surface\n");
  for (const double frac : {0.0, 0.01, 0.05, 0.2, 0.5, 0.9, 0.999}) {
    const std::size_t cut = static_cast<std::size_t>(frac * static_cast<double>(bytes.size()));
    if (cut == 0) continue;
    SCOPED_TRACE("cut at " + std::to_string(cut) + " of " + std::to_string(bytes.size()));
    write_all(path("cut.pcd"), bytes.substr(0, cut));
    expect_refusal(fit({path("cut.pcd").string(), "--surface-out", surface.string()}), 1, "sqpose fit: ",
                   path("cut.pcd").string());
    EXPECT_EQ(read_all(surface), "the previous surface\n");
    EXPECT_EQ(others({"good.pcd", "cut.pcd", "surface.ply"}), std::vector<std::string>{});
  }
  // The untruncated file fits and replaces the surface file whole.
  const Child ok = fit({good.string(), "--surface-out", surface.string()});
  EXPECT_EQ(ok.exit_code, 0) << describe(ok);
  auto s = sqpose::io::read_ply(surface.string());
  ASSERT_TRUE(s.has_value()) << sqpose::test::text(s.error());
  EXPECT_EQ(s->points.size(), 64u * 128u);
}

TEST_F(BadInput, FitRefusesHeadersThatClaimHugeCloudsWithoutAllocatingThem) {
  const std::string cases[] = {
      kPcdHeader + "WIDTH 50000000\nHEIGHT 1\nPOINTS 50000000\nDATA binary\n" + std::string(1200, '\0'),
      kPcdHeader + "WIDTH 50000000\nHEIGHT 1\nPOINTS 50000000\nDATA ascii\n1 2 3\n",
      kPcdHeader + "WIDTH 4000000000\nHEIGHT 4000000000\nPOINTS 16000000000000000000\nDATA binary\n",
      kPcdHeader + "WIDTH 1000\nHEIGHT 1000\nPOINTS 1000000\nDATA binary_compressed\n" +
          std::string("\x10\x00\x00\x00\x00\x2d\x31\x01", 8) + std::string(16, 'A'),
      "ply\nformat binary_little_endian 1.0\nelement vertex 49999999\nproperty float x\n"
      "property float y\nproperty float z\nend_header\n" + std::string(120, '\0'),
      "ply\nformat ascii 1.0\nelement face 4000000000\nproperty list uint int i\nelement vertex 1\n"
      "property float x\nproperty float y\nproperty float z\nend_header\n3 1 2 3\n",
  };
  int i = 0;
  for (const std::string& c : cases) {
    const std::string name = "huge" + std::to_string(i++) + (c.rfind("ply", 0) == 0 ? ".ply" : ".pcd");
    SCOPED_TRACE(name);
    write_all(path(name), c);
    expect_refusal(fit({path(name).string()}), 1, "sqpose fit: ");
  }
}

TEST_F(BadInput, FitRefusesASparseFileLargerThanTheReadLimitWithoutReadingIt) {
  const fs::path big = path("big.pcd");
  {
    std::ofstream f(big, std::ios::binary);
    f << kPcdHeader << "POINTS 1\nDATA ascii\n";
  }
  std::error_code ec;
  fs::resize_file(big, std::uintmax_t{5} << 30, ec);  // 5 GiB, sparse
  if (ec) GTEST_SKIP() << "cannot make a 5 GiB sparse file here: " << ec.message();
  expect_refusal(fit({big.string()}), 1, "sqpose fit: ", "too large");
}

TEST_F(BadInput, FitRefusesNaNFilledAndDegenerateClouds) {
  std::string all_nan = kPcdHeader + "WIDTH 200\nHEIGHT 1\nPOINTS 200\nDATA ascii\n";
  for (int i = 0; i < 200; ++i) all_nan += (i % 2 ? "nan nan nan\n" : "nan 1 inf\n");
  write_all(path("nan.pcd"), all_nan);
  expect_refusal(fit({path("nan.pcd").string()}), 1, "sqpose fit: ");

  std::string line = kPcdHeader + "WIDTH 200\nHEIGHT 1\nPOINTS 200\nDATA ascii\n";
  for (int i = 0; i < 200; ++i) line += std::to_string(0.001 * i) + " " + std::to_string(0.002 * i) + " 1\n";
  write_all(path("collinear.pcd"), line);
  expect_refusal(fit({path("collinear.pcd").string()}), 1, "sqpose fit: ");

  std::string huge = kPcdHeader + "WIDTH 100\nHEIGHT 1\nPOINTS 100\nDATA ascii\n";
  for (int i = 0; i < 100; ++i) huge += (i % 3 ? "1e38 -3e38 " : "1e-30 2e-30 ") + std::to_string(i) + "\n";
  write_all(path("extreme.pcd"), huge);
  const Child r = fit({path("extreme.pcd").string()});
  // Extreme magnitudes may fit or be refused; either way no crash, no non-finite JSON.
  EXPECT_FALSE(r.timed_out);
  EXPECT_EQ(r.signal, 0) << describe(r);
  EXPECT_TRUE(r.exit_code == 0 || r.exit_code == 1) << describe(r);
  if (r.exit_code == 0) {
    EXPECT_EQ(r.out.find("nan"), std::string::npos) << describe(r);
    EXPECT_EQ(r.out.find("inf"), std::string::npos) << describe(r);
  }

  // Half NaN: the finite half is fitted, the NaNs counted.
  const fs::path good = synth_cloud("good.pcd");
  auto c = sqpose::io::read_pcd(good.string());
  ASSERT_TRUE(c.has_value());
  for (std::size_t i = 0; i < c->points.size(); i += 2) c->points[i].setConstant(std::numeric_limits<float>::quiet_NaN());
  ASSERT_TRUE(sqpose::test::is_ok(sqpose::io::write_pcd(path("half.pcd").string(), *c)));
  const Child h = fit({path("half.pcd").string()});
  ASSERT_EQ(h.exit_code, 0) << describe(h);
  EXPECT_NE(h.out.find("\"points_finite\":" + std::to_string(c->points.size() / 2)), std::string::npos) << h.out;
}

TEST_F(BadInput, FitRefusesWrongTypedFiles) {
  // A PNG named .pcd, a PCD named .ply, text named .pcd, a name with no extension.
  write_all(path("image.pcd"), std::string("\x89PNG\r\n\x1a\n", 8) + std::string(64, 'x'));
  expect_refusal(fit({path("image.pcd").string()}), 1, "sqpose fit: ");
  const fs::path good = synth_cloud("good.pcd");
  fs::copy_file(good, path("cloud.ply"));
  expect_refusal(fit({path("cloud.ply").string()}), 1, "sqpose fit: ", "PLY");
  write_all(path("notes.pcd"), "VERSION 0.7\nFIELDS x y z\nthese are notes, not a header\n");
  expect_refusal(fit({path("notes.pcd").string()}), 1, "sqpose fit: ");
  write_all(path("noext"), "hello\n");
  expect_refusal(fit({path("noext").string()}), 1, "sqpose fit: ", "unknown point-cloud format");
}

TEST_F(BadInput, FitRefusesBadOptionsWithExitTwo) {
  const fs::path good = synth_cloud("good.pcd");
  const std::vector<std::vector<std::string>> bad = {
      {"--method", "best"},       {"--smax", "-1"},           {"--smax", "nan"},
      {"--smin", "0"},            {"--scales", "0"},          {"--scales", "1000000"},
      {"--tau", "-0.1"},          {"--robust", "inf"},        {"--plane", "0,0,0,1"},
      {"--plane", "1,2,3"},       {"--plane", "a,b,c,d"},     {"--time-limit-ms", "0"},
      {"--time-limit-ms", "nan"}, {"--smax", "0.001", "--smin", "0.01"}, {"--frobnicate", "1"},
  };
  for (const auto& opts : bad) {
    std::vector<std::string> args{good.string()};
    args.insert(args.end(), opts.begin(), opts.end());
    SCOPED_TRACE(opts[0] + " " + opts[1]);
    expect_refusal(fit(args), 2, "sqpose fit: ");
  }
  expect_refusal(run({SQPOSE_CLI, "fit"}), 2, "sqpose fit: ");
  expect_refusal(run({SQPOSE_CLI, "fit", good.string(), good.string()}), 2, "sqpose fit: ");
  EXPECT_EQ(run({SQPOSE_CLI, "frobnicate"}).exit_code, 2);
}

TEST_F(BadInput, FitSurfaceOutIntoAMissingDirectoryFailsWholeAndPrintsNoResult) {
  const fs::path good = synth_cloud("good.pcd");
  const std::string target = path("no/such/dir/surface.ply").string();
  expect_refusal(fit({good.string(), "--surface-out", target}), 1, "sqpose fit: ", target);
  EXPECT_FALSE(fs::exists(path("no")));
}

TEST_F(BadInput, FitSurfaceOutOntoADirectoryFailsAndLeavesNoTemporaryFile) {
  const fs::path good = synth_cloud("good.pcd");
  fs::create_directory(path("surface.ply"));
  expect_refusal(fit({good.string(), "--surface-out", path("surface.ply").string()}), 1, "sqpose fit: ");
  EXPECT_TRUE(fs::is_directory(path("surface.ply")));
  EXPECT_EQ(others({"good.pcd", "surface.ply"}), std::vector<std::string>{});
}

// ---- sqpose scene ----

std::string png_header_only(std::uint32_t w, std::uint32_t h) {
  // Signature + IHDR (16-bit grey) with a correct CRC, then nothing: a truncated PNG.
  std::string ihdr = "IHDR";
  for (std::uint32_t v : {w, h}) {
    for (int s = 24; s >= 0; s -= 8) ihdr += static_cast<char>((v >> s) & 0xFF);
  }
  ihdr += std::string("\x10\x00\x00\x00\x00", 5);
  std::uint32_t crc = 0xFFFFFFFFu;
  for (unsigned char c : ihdr) {
    crc ^= c;
    for (int k = 0; k < 8; ++k) crc = (crc >> 1) ^ (0xEDB88320u & (0u - (crc & 1u)));
  }
  crc ^= 0xFFFFFFFFu;
  std::string out("\x89PNG\r\n\x1a\n", 8);
  out += std::string("\x00\x00\x00\x0d", 4) + ihdr;
  for (int s = 24; s >= 0; s -= 8) out += static_cast<char>((crc >> s) & 0xFF);
  return out;
}

TEST_F(BadInput, SceneRefusesBadDepthImagesAndLeavesThePictureAlone) {
  const fs::path picture = path("picture.png");
  write_all(picture, "the previous picture");
  struct Case {
    std::string name, bytes, needle;
  };
  const std::vector<Case> cases = {
      {"truncated.png", png_header_only(640, 480), "PNG"},
      {"giant.png", png_header_only(65535, 65535), ""},
      {"zero.png", png_header_only(0, 480), ""},
      {"notpng.png", "GIF89a........", "not a PNG"},
      {"p2.pgm", "P2\n2 2\n65535\n1 2 3 4\n", "P5"},
      {"maxval.pgm", "P5\n2 2\n255\n\x01\x02\x03\x04", "maxval"},
      {"short.pgm", "P5\n640 480\n65535\n" + std::string(1000, '\x01'), "truncated"},
      {"giant.pgm", "P5\n100000 100000\n65535\n" + std::string(10, '\x01'), "size"},
      {"flat.pcd", kPcdHeader + "WIDTH 3\nHEIGHT 1\nPOINTS 3\nDATA ascii\n1 1 1\n2 2 2\n3 3 3\n", "organised"},
      {"wrongtype.pcd", std::string("\x89PNG\r\n\x1a\n", 8), ""},
  };
  for (const Case& c : cases) {
    SCOPED_TRACE(c.name);
    write_all(path(c.name), c.bytes);
    expect_refusal(run({SQPOSE_CLI, "scene", path(c.name).string(), "--png-out", picture.string()}), 1,
                   "sqpose scene: ", c.needle);
    EXPECT_EQ(read_all(picture), "the previous picture");
  }
  EXPECT_EQ(others({"picture.png", "truncated.png", "giant.png", "zero.png", "notpng.png", "p2.pgm", "maxval.pgm",
                    "short.pgm", "giant.pgm", "flat.pcd", "wrongtype.pcd"}),
            std::vector<std::string>{});
}

TEST_F(BadInput, SceneRefusesBadOptions) {
  write_all(path("d.pgm"), "P5\n2 2\n65535\n" + std::string(8, '\x01'));
  for (const auto& opt : std::vector<std::vector<std::string>>{{"--intrinsics", "nan,1,2,3"},
                                                                {"--intrinsics", "1,2,3"},
                                                                {"--depth-scale", "-5"},
                                                                {"--depth-scale", "inf"},
                                                                {"--bogus", "1"}}) {
    SCOPED_TRACE(opt[0] + " " + opt[1]);
    expect_refusal(run({SQPOSE_CLI, "scene", path("d.pgm").string(), opt[0], opt[1]}), 2, "sqpose scene: ");
  }
}

// ---- sqpose synth ----

TEST_F(BadInput, SynthRefusesBadTargetsAndSeeds) {
  expect_refusal(run({SQPOSE_CLI, "synth", path("no/dir/x.pcd").string()}), 1, "sqpose synth: ");
  EXPECT_FALSE(fs::exists(path("no")));
  fs::create_directory(path("taken.pcd"));
  expect_refusal(run({SQPOSE_CLI, "synth", path("taken.pcd").string()}), 1, "sqpose synth: ");
  EXPECT_EQ(others({"taken.pcd"}), std::vector<std::string>{});
  expect_refusal(run({SQPOSE_CLI, "synth", path("x.pcd").string(), "--seed", "-1"}), 2, "sqpose synth: ");
  expect_refusal(run({SQPOSE_CLI, "synth", path("x.pcd").string(), "--seed", "1e3"}), 2, "sqpose synth: ");
  expect_refusal(run({SQPOSE_CLI, "synth"}), 2, "sqpose synth: ");
  EXPECT_FALSE(fs::exists(path("x.pcd")));
}

// ---- sqposed ----

Child check_config(const fs::path& p) { return run({SQPOSED, "--check-config", p.string()}, 60); }

TEST_F(BadInput, DaemonCheckConfigRefusesMissingDeviceAndHugeFiles) {
  expect_refusal(check_config(path("none.conf")), 1, "sqposed: ", "cannot open");
  // /dev/zero never ends: the daemon must not read it (and hold it) without bound.
  expect_refusal(check_config("/dev/zero"), 1, "sqposed: ", "not a regular file");
  fs::create_directory(path("dir.conf"));
  expect_refusal(check_config(path("dir.conf")), 1, "sqposed: ");
  const fs::path big = path("big.conf");
  {
    std::ofstream f(big, std::ios::binary);
    f << "[can]\ninterface = can0\n";
  }
  fs::resize_file(big, std::uintmax_t{3} << 30);  // 3 GiB of NULs after a valid start (sparse)
  expect_refusal(check_config(big), 1, "sqposed: ", "larger than");
}

TEST_F(BadInput, DaemonCheckConfigNamesFileLineAndKeyOfBadValues) {
  struct Case {
    std::string text, needle;
  };
  const std::vector<Case> cases = {
      {"[can]\nbase_id = 0x681\n", ":2: [can] base_id"},
      {"[can]\nbase_id = banana\n", ":2: [can] base_id"},
      {"[can]\ninterface = \n", ":2: [can] interface"},
      {"[timeouts]\nstatus_period_ms = 99999999999999999999\n", ":2: [timeouts] status_period_ms"},
      {"[timeouts]\nstatus_period_ms = 1e2\n", ":2: [timeouts] status_period_ms"},
      {"[intrinsics]\nsource = manual\nfx = nan\n", ":3: [intrinsics] fx"},
      {"[intrinsics]\nfy = inf\n", ":2: [intrinsics] fy"},
      {"[extrinsics]\nrpy_deg = 1 2\n", ":2: [extrinsics] rpy_deg"},
      {"[extrinsics]\ntranslation_m = nan 0 0\n", ":2: [extrinsics] translation_m"},
      {"[scene]\nmin_depth_m = -1\n", ":2: [scene] min_depth_m"},
      {"[scene]\nmin_cluster_points = 5\n", ":2: [scene] min_cluster_points"},
      {"[models]\nslots = 16\n", ":2: [models] slots"},
      {"[nosuch]\nkey = 1\n", ":2: [nosuch] key"},
      {"key = 1\n", ":1:"},
      {"[can]\nthis line has no equals sign\n", ":2:"},
      {std::string("[can]\ninterface = c\0an0\n", 24), ""},
      {std::string(5000, '['), ""},
  };
  int i = 0;
  for (const Case& c : cases) {
    const fs::path p = path("bad" + std::to_string(i++) + ".conf");
    write_all(p, c.text);
    SCOPED_TRACE(c.text.substr(0, 60));
    const Child r = check_config(p);
    if (c.needle.empty() && r.exit_code == 0) continue;  // odd but valid: fine if accepted
    expect_refusal(r, 1, "sqposed: " + p.string(), c.needle);
  }
}

TEST_F(BadInput, DaemonStartupRefusesBadConfigurationsAndArguments) {
  const fs::path p = path("bad.conf");
  write_all(p, "[depth]\nsource = replay\n");  // replay without a directory
  const Child r = run({SQPOSED, "--config", p.string()}, 60);
  EXPECT_EQ(r.exit_code, 1) << describe(r);
  EXPECT_NE(r.err.find("replay_dir"), std::string::npos) << describe(r);
  EXPECT_EQ(r.err.find('\n'), r.err.size() - 1) << describe(r);
  EXPECT_LT(r.max_rss_kb, kRssLimitKb) << describe(r);
  EXPECT_EQ(run({SQPOSED, "--config", path("none.conf").string()}, 60).exit_code, 1);
  for (const auto& args : std::vector<std::vector<std::string>>{{"--frobnicate"},
                                                                 {"--command", "locate"},
                                                                 {"--board", "moon"},
                                                                 {"--check-config"}}) {
    std::vector<std::string> argv{SQPOSED};
    argv.insert(argv.end(), args.begin(), args.end());
    SCOPED_TRACE(args.back());
    const Child b = run(argv, 60);
    EXPECT_EQ(b.exit_code, 2) << describe(b);
    EXPECT_TRUE(b.out.empty()) << describe(b);
    EXPECT_FALSE(b.err.empty()) << describe(b);
  }
  // The simulated board is a program of its own, which sqposed names.
  expect_refusal(run({SQPOSED, "--board", "sim"}, 60), 2, "sqposed: ", "run sqposed-sim");
}

// ---- sqposed-sim ----

TEST_F(BadInput, SimulatedBoardRefusesBadArguments) {
  for (const auto& args : std::vector<std::vector<std::string>>{{"--seed", "x"},
                                                                 {"--seed", "-"},
                                                                 {"--command", "dance"},
                                                                 {"--frame", "moon"},
                                                                 {"--select", "farthest"},
                                                                 {"--soak", "0"},
                                                                 {"--soak", "1e3"}}) {
    SCOPED_TRACE(args.front() + " " + args.back());
    std::vector<std::string> argv{SQPOSED_SIM};
    argv.insert(argv.end(), args.begin(), args.end());
    expect_refusal(run(argv, 60), 2, "sqposed-sim: ", args.front());
  }
  for (const auto& args : std::vector<std::vector<std::string>>{{"--frobnicate"}, {"--board", "sim"}, {"--seed"}}) {
    std::vector<std::string> argv{SQPOSED_SIM};
    argv.insert(argv.end(), args.begin(), args.end());
    SCOPED_TRACE(args.front());
    const Child b = run(argv, 60);
    EXPECT_EQ(b.exit_code, 2) << describe(b);
    EXPECT_TRUE(b.out.empty()) << describe(b);
    EXPECT_EQ(b.err.rfind("sqposed-sim: unknown argument", 0), 0u) << describe(b);
  }
}

}  // namespace
