// SPDX-License-Identifier: BSD-3-Clause
// Learned model slots on disk: round trip, a power cut at every byte of a write loses
// nothing, torn or edited files are refused.
#include <gtest/gtest.h>

#include <unistd.h>

#include <cstdio>
#include <fstream>
#include <sstream>

#include "sqpose/app/model_store.hpp"

namespace sqpose::app {
namespace {

struct StoreTest : ::testing::Test {
  std::string dir, path;
  void SetUp() override {
    char d[] = "/tmp/sqpose-models-XXXXXX";
    ASSERT_NE(::mkdtemp(d), nullptr);
    dir = d;
    path = dir + "/models.txt";
  }
  void TearDown() override {
    ::unlink(path.c_str());
    ::unlink((path + ".tmp").c_str());
    ::rmdir(dir.c_str());
  }
  static Model model(double a, double b, double c) {
    Model m;
    m.semi_axes = Vec3d(a, b, c);
    m.e1 = 0.3;
    m.e2 = 0.8;
    return m;
  }
  std::string read() const {
    std::ifstream in(path);
    std::stringstream s;
    s << in.rdbuf();
    return s.str();
  }
};

TEST_F(StoreTest, MissingFileIsAnEmptyStore) {
  ModelStore s(path, 8);
  EXPECT_TRUE(s.load().ok());
  for (int k = 0; k <= 9; ++k) EXPECT_FALSE(s.slot(k).used);
}

TEST_F(StoreTest, StoredSlotsSurviveAReload) {
  ModelStore s(path, 8);
  ASSERT_TRUE(s.store(3, model(0.06, 0.03, 0.04)).ok());
  ASSERT_TRUE(s.store(1, model(0.1, 0.1, 0.2)).ok());
  EXPECT_EQ(s.store(9, model(1, 1, 1)).code(), Errc::out_of_range);
  ModelStore t(path, 8);
  const Status loaded = t.load();
  ASSERT_TRUE(loaded.ok()) << loaded.message().c_str();
  ASSERT_TRUE(t.slot(3).used);
  EXPECT_TRUE(t.slot(3).semi_axes.isApprox(Vec3d(0.03, 0.04, 0.06)));  // sorted
  EXPECT_NEAR(t.slot(3).e1, 0.3, 1e-9);
  EXPECT_TRUE(t.slot(1).used);
  EXPECT_FALSE(t.slot(2).used);
  EXPECT_TRUE(matches(t.slot(3), Vec3d(0.041, 0.062, 0.029)));
  EXPECT_FALSE(matches(t.slot(3), Vec3d(0.041, 0.09, 0.029)));
}

TEST_F(StoreTest, APowerCutAtAnyByteOfAWriteLosesNothing) {
  ModelStore s(path, 8);
  ASSERT_TRUE(s.store(2, model(0.05, 0.05, 0.05)).ok());
  const std::string before = read();
  // The next write (slot 5 added) is about 120 bytes: cut it at every length.
  for (long cut = 0; cut < 200; ++cut) {
    ModelStore w(path, 8);
    const Status loaded = w.load();
    ASSERT_TRUE(loaded.ok()) << "after a cut at " << cut << ": " << loaded.message().c_str();
    w.simulate_power_cut_after(cut);
    const Status st = w.store(5, model(0.02, 0.03, 0.04));
    if (st.ok()) {  // the whole file fitted: the write completed before the "cut"
      EXPECT_GE(cut, 90);
      break;
    }
    EXPECT_FALSE(w.slot(5).used) << "memory unchanged by a failed store";
    EXPECT_EQ(read(), before) << "the file is untouched by a cut at byte " << cut;
    ModelStore r(path, 8);
    const Status reloaded = r.load();
    ASSERT_TRUE(reloaded.ok()) << reloaded.message().c_str();
    EXPECT_TRUE(r.slot(2).used);
    EXPECT_FALSE(r.slot(5).used);
  }
  // A later store over the leftover temporary file works.
  ModelStore w(path, 8);
  ASSERT_TRUE(w.load().ok());
  ASSERT_TRUE(w.store(5, model(0.02, 0.03, 0.04)).ok());
  ModelStore r(path, 8);
  ASSERT_TRUE(r.load().ok());
  EXPECT_TRUE(r.slot(2).used);
  EXPECT_TRUE(r.slot(5).used);
}

TEST_F(StoreTest, TornOrEditedFilesAreRefused) {
  ModelStore s(path, 8);
  ASSERT_TRUE(s.store(2, model(0.05, 0.05, 0.05)).ok());
  const std::string good = read();
  for (const std::string& bad : {good.substr(0, good.size() / 2), good.substr(0, good.size() - 3),
                                 std::string("garbage\n"), [&] { std::string e = good; e[good.find("0.05")] = '9'; return e; }()}) {
    std::ofstream(path, std::ios::trunc) << bad;
    ModelStore r(path, 8);
    const Status st = r.load();
    EXPECT_EQ(st.code(), Errc::invalid_argument) << bad;
    const std::string said(st.message().view());
    EXPECT_EQ(said.rfind(path + ": ", 0), 0u) << said;
    EXPECT_TRUE(said == path + ": not a complete sqpose model file (header or checksum wrong): ignored" ||
                said.rfind(path + ": malformed line '", 0) == 0)
        << said;
    EXPECT_FALSE(r.slot(2).used);
  }
}

}  // namespace
}  // namespace sqpose::app
