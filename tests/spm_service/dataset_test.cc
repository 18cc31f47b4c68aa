// Tests of the SPM training shards (spm_service/dataset.h).
#include "spm_service/dataset.h"

#include <filesystem>
#include <fstream>
#include <string>

#include <gtest/gtest.h>

namespace predrecon::spm {
namespace {

TEST(DatasetTest, ShardRoundTripWithinQuantisation) {
  BuildingRecord r;
  r.building_index = 3;
  r.seed = 42;
  r.split = Split::kVal;
  for (int i = 0; i < 100; ++i) r.target_m.emplace_back(0.37f * i - 15.f, 0.11f * i, 0.05f * i);
  PartialView v;
  v.flight = FlightKind::kArc;
  v.frames = 17;
  v.completeness = 0.42f;
  v.points_m = {r.target_m.begin(), r.target_m.begin() + 30};
  r.views = {v, v};
  const std::string path = (std::filesystem::temp_directory_path() / "spm_dataset_test.bin").string();
  ASSERT_TRUE(WriteShard(path, {r}).ok());
  auto read = ReadShard(path);
  ASSERT_TRUE(read.ok()) << read.status();
  ASSERT_EQ(read->size(), 1u);
  const BuildingRecord& s = (*read)[0];
  EXPECT_EQ(s.building_index, 3u);
  EXPECT_EQ(s.seed, 42u);
  EXPECT_EQ(s.split, Split::kVal);
  ASSERT_EQ(s.target_m.size(), 100u);
  ASSERT_EQ(s.views.size(), 2u);
  EXPECT_EQ(s.views[1].flight, FlightKind::kArc);
  EXPECT_EQ(s.views[1].frames, 17u);
  EXPECT_FLOAT_EQ(s.views[1].completeness, 0.42f);
  const float step = 37.0f / 65535.0f;  // largest extent / 65535
  for (int i = 0; i < 100; ++i) EXPECT_LT((s.target_m[i] - r.target_m[i]).cwiseAbs().maxCoeff(), step) << i;

  std::ofstream(path, std::ios::binary | std::ios::trunc) << "PRSPMDS\n\x01";  // truncated
  EXPECT_EQ(ReadShard(path).status().code(), absl::StatusCode::kDataLoss);
  std::filesystem::remove(path);
}

TEST(DatasetTest, SplitIsDeterministicAndRoughlyProportional) {
  int counts[3] = {0, 0, 0};
  for (uint32_t i = 0; i < 2000; ++i) {
    const Split s = SplitOfBuilding(1, i, 0.1, 0.1);
    EXPECT_EQ(s, SplitOfBuilding(1, i, 0.1, 0.1));
    ++counts[static_cast<int>(s)];
  }
  EXPECT_NEAR(counts[1], 200, 60);
  EXPECT_NEAR(counts[2], 200, 60);
}

}  // namespace
}  // namespace predrecon::spm
