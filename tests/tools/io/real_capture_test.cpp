// SPDX-License-Identifier: BSD-3-Clause
// sqpose::io on the real captures (SQPOSE_REAL_DATA_DIR, read in place; skipped when
// absent).
#include <gtest/gtest.h>

#include <algorithm>
#include <cstdint>
#include <map>
#include <string>

#include "io_test_support.hpp"

namespace sqpose::io_test {
namespace {

// ---------------------------------------------------------------------------------------
// Real captures, read in place.

class RealData : public ::testing::Test {
 protected:
  void SetUp() override {
    if (!fs::is_directory(SQPOSE_SHARED_DATA)) {
      GTEST_SKIP() << "the real captures are absent (SQPOSE_REAL_DATA_DIR): " << SQPOSE_SHARED_DATA;
    }
  }
  static std::string path(const char* rel) { return std::string(SQPOSE_SHARED_DATA) + "/" + rel; }
  static std::size_t finite(const Cloud& c) {
    return static_cast<std::size_t>(std::count_if(c.points.begin(), c.points.end(),
                                                  [](const Vec3f& p) { return sqpose::is_finite(p); }));
  }
};

TEST_F(RealData, MilkIsUnorganisedAndFinite) {
  const CloudResult r = sqpose::io::read_pcd(path("pcl_test/milk.pcd"));
  ASSERT_TRUE(r.has_value()) << error_text(r.error());
  EXPECT_EQ(r->points.size(), 13704u);
  EXPECT_EQ(r->width, 13704u);
  EXPECT_EQ(r->height, 1u);
  EXPECT_FALSE(r->organised());
  EXPECT_EQ(finite(*r), 13704u);
  EXPECT_TRUE(r->labels.empty());
  // Camera frame, in front of the sensor (SOURCES.md: scene depth 0.50-2.06 m).
  for (const Vec3f& p : r->points) ASSERT_TRUE(p.z() > 0.4f && p.z() < 2.1f) << p.transpose();
}

TEST_F(RealData, MosdTest0LabelsMatchTheDatasetDoc) {
  const CloudResult r = sqpose::io::read_cloud(path("mosd/test0.pcd"));
  ASSERT_TRUE(r.has_value()) << error_text(r.error());
  EXPECT_TRUE(r->organised());
  EXPECT_EQ(r->width, 640u);
  EXPECT_EQ(r->height, 480u);
  ASSERT_EQ(r->points.size(), 307200u);
  EXPECT_EQ(finite(*r), 189198u);
  ASSERT_EQ(r->labels.size(), 307200u);
  std::size_t table = 0;
  std::map<std::uint32_t, std::size_t> objects;
  for (std::uint32_t l : r->labels) {
    if (l >= 1 && l <= 9) ++table;
    if (l >= 20) ++objects[l / 10];
  }
  EXPECT_EQ(table, 162732u);
  EXPECT_EQ(objects, (std::map<std::uint32_t, std::size_t>{{2, 16630}, {3, 9836}}));
}

TEST_F(RealData, MilkSceneIsOrganised) {
  const CloudResult r = sqpose::io::read_pcd(path("pcl_test/milk_cartoon_all_small_clorox.pcd"));
  ASSERT_TRUE(r.has_value()) << error_text(r.error());
  EXPECT_TRUE(r->organised());
  EXPECT_EQ(r->width, 640u);
  EXPECT_EQ(r->height, 480u);
  ASSERT_EQ(r->points.size(), 307200u);
  EXPECT_EQ(finite(*r), 241407u);
}

}  // namespace
}  // namespace sqpose::io_test
