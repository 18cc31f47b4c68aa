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

// Every kind of partial flight keeps the drone outside the building's bounds
// (the orbits once cut a large block's corners), and the two mission-like
// kinds look as a mission does: the first look turns 92 degrees on the spot,
// the high pass flies straight over the roof.
TEST(RandomFlightTest, EveryKindStaysOutsideTheBuildingAndTheMissionKindsFlyAsMissionsDo) {
  const std::vector<Bounds3d> buildings = {
      Bounds3d(Eigen::Vector3d(-17, -13, 0), Eigen::Vector3d(17, 13, 9)),   // a large block
      Bounds3d(Eigen::Vector3d(-3, -12, 0), Eigen::Vector3d(3, 12, 14)),    // a narrow, tall one
      Bounds3d(Eigen::Vector3d(2, 5, 0), Eigen::Vector3d(9, 11, 6))};       // off the origin
  int kinds[kFlightKinds] = {};
  std::mt19937_64 rng(7);
  for (const Bounds3d& b : buildings) {
    for (int n = 0; n < 200; ++n) {
      const PartialFlight f = RandomFlight(b, 24, FlightSet::kMissions, rng);
      ASSERT_EQ(f.poses.size(), 24u);
      ASSERT_EQ(f.pitch_rad.size(), 24u);
      ++kinds[static_cast<int>(f.kind)];
      for (const Pose4& p : f.poses) {
        EXPECT_FALSE(b.contains(p.position_m)) << FlightKindName(f.kind) << " at " << p.position_m.transpose();
        EXPECT_GT(p.position_m.z(), b.min().z());
      }
      if (f.kind == FlightKind::kFirstLook) {
        for (const Pose4& p : f.poses) EXPECT_EQ(p.position_m, f.poses.front().position_m);
        EXPECT_NEAR(YawDistance(f.poses.front().yaw_rad, f.poses.back().yaw_rad), 92.0 * M_PI / 180.0, 1e-6);
        // Facing the building half-way through the turn.
        const Pose4& mid = f.poses[12];
        const Eigen::Vector2d to_c = b.center().head<2>() - mid.position_m.head<2>();
        EXPECT_LT(YawDistance(mid.yaw_rad, std::atan2(to_c.y(), to_c.x())), 5.0 * M_PI / 180.0);
      }
      if (f.kind == FlightKind::kHighPass) {
        const Eigen::Vector3d a = f.poses.front().position_m, e = f.poses.back().position_m;
        for (const Pose4& p : f.poses) {
          EXPECT_GE(p.position_m.z(), b.max().z() + 2.0);
          const Eigen::Vector3d ap = p.position_m - a;
          EXPECT_LT((ap - ap.dot((e - a).normalized()) * (e - a).normalized()).norm(), 1e-6);  // on the line
        }
        // Starts and ends beyond the footprint.
        const Bounds3d footprint(Eigen::Vector3d(b.min().x(), b.min().y(), -1e9), Eigen::Vector3d(b.max().x(), b.max().y(), 1e9));
        EXPECT_FALSE(footprint.contains(a));
        EXPECT_FALSE(footprint.contains(e));
        for (double pitch : f.pitch_rad) EXPECT_LT(pitch, 0.0);
      }
    }
  }
  for (int k = 0; k < kFlightKinds; ++k) EXPECT_GT(kinds[k], 60) << FlightKindName(static_cast<FlightKind>(k));
  // The shipped weights' flights: the first three kinds only, and their
  // orbits cut the large block's corners (why kMissions exists).
  int inside = 0;
  for (int n = 0; n < 200; ++n) {
    const PartialFlight f = RandomFlight(buildings[0], 24, FlightSet::kShipped, rng);
    EXPECT_LT(static_cast<int>(f.kind), 3);
    for (const Pose4& p : f.poses) inside += buildings[0].contains(p.position_m);
  }
  EXPECT_GT(inside, 0);
}

}  // namespace predrecon::spm
