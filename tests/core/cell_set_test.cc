#include "core/cell_set.h"

#include <random>

#include <gmock/gmock.h>
#include <gtest/gtest.h>

#include "predrecon/v1/planner.pb.h"

namespace predrecon {
namespace {

TEST(CellSetTest, KeysRoundTripAndStayFewBytesPerCell) {
  // The cells of a 10 x 10 m wall, 0.5 m each, two layers deep.
  std::vector<uint64_t> keys;
  for (double y = -5; y < 5; y += 0.5)
    for (double z = 0; z < 10; z += 0.5)
      for (double x : {3.1, 3.6}) {
        uint64_t k;
        ASSERT_TRUE(CellKey(Eigen::Vector3d(x, y, z), 0.5, &k));
        keys.push_back(k);
      }
  std::sort(keys.begin(), keys.end());
  ASSERT_EQ(std::unique(keys.begin(), keys.end()), keys.end());
  v1::CellSet set;
  SetCellSet(keys, 0.5, &set);
  EXPECT_EQ(set.count(), keys.size());
  EXPECT_LT(set.keys().size(), 4 * keys.size());  // a key is 8 bytes
  auto back = DecodeCellSet(set, "cells");
  ASSERT_TRUE(back.ok()) << back.status();
  EXPECT_EQ(*back, keys);
  // Random keys over the whole range too.
  std::mt19937_64 rng(7);
  std::vector<uint64_t> wide;
  for (int i = 0; i < 1000; ++i) wide.push_back(rng() >> 1);
  std::sort(wide.begin(), wide.end());
  wide.erase(std::unique(wide.begin(), wide.end()), wide.end());
  EXPECT_EQ(DecodeCellKeys(EncodeCellKeys(wide), "k").value(), wide);
  EXPECT_TRUE(DecodeCellKeys("", "k").value().empty());
}

TEST(CellSetTest, NeighbouringPointsShareACellAndFarOnesHaveNone) {
  uint64_t a, b, c;
  ASSERT_TRUE(CellKey(Eigen::Vector3d(1.05, 2.05, 3.05), 0.5, &a));
  ASSERT_TRUE(CellKey(Eigen::Vector3d(1.45, 2.45, 3.45), 0.5, &b));
  ASSERT_TRUE(CellKey(Eigen::Vector3d(1.55, 2.05, 3.05), 0.5, &c));
  EXPECT_EQ(a, b);
  EXPECT_NE(a, c);
  ASSERT_TRUE(CellKey(Eigen::Vector3d(-0.1, -0.1, -0.1), 0.5, &a));
  ASSERT_TRUE(CellKey(Eigen::Vector3d(0.1, 0.1, 0.1), 0.5, &b));
  EXPECT_NE(a, b) << "floor, not truncation";
  EXPECT_FALSE(CellKey(Eigen::Vector3d(1e6, 0, 0), 0.5, &a));
  EXPECT_FALSE(CellKey(Eigen::Vector3d(std::nan(""), 0, 0), 0.5, &a));
  EXPECT_FALSE(CellKey(Eigen::Vector3d(0, 0, 0), 0.0, &a));
}

TEST(CellSetTest, BadBytesAndCountsAreRefusedNamingTheField) {
  EXPECT_THAT(DecodeCellKeys(std::string(1, '\x80'), "s.keys").status().message(),
              ::testing::HasSubstr("s.keys: truncated"));
  EXPECT_THAT(DecodeCellKeys(std::string("\x05\x00", 2), "s.keys").status().message(),
              ::testing::HasSubstr("not ascending"));
  EXPECT_THAT(DecodeCellKeys(std::string(12, '\xff'), "s.keys").status().message(),
              ::testing::HasSubstr("longer than 9 bytes"));
  v1::CellSet set;
  SetCellSet({1, 2, 3}, 0.5, &set);
  set.set_count(2);
  EXPECT_THAT(DecodeCellSet(set, "state.covered_cells").status().message(),
              ::testing::HasSubstr("state.covered_cells.count: 2 but the keys hold 3 cells"));
  set.set_count(3);
  set.set_cell_m(-1);
  EXPECT_THAT(DecodeCellSet(set, "state.covered_cells").status().message(), ::testing::HasSubstr("cell_m"));
  EXPECT_TRUE(DecodeCellSet(v1::CellSet(), "empty").value().empty());
}

}  // namespace
}  // namespace predrecon
