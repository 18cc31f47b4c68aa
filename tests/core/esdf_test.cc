#include "core/esdf.h"

#include <cstdio>
#include <random>

#include <gtest/gtest.h>

namespace predrecon {
namespace {

// Occupies or frees a voxel through the log-odds model.
void Set(VoxelMap* map, const Eigen::Vector3i& v, bool occupied, std::vector<Eigen::Vector3i>* occ,
         std::vector<Eigen::Vector3i>* freed) {
  VoxelState before, after;
  for (int i = 0; i < 6; ++i) {
    map->Update(v, occupied, &before, &after);
    if (before != VoxelState::kOccupied && after == VoxelState::kOccupied) occ->push_back(v);
    if (before == VoxelState::kOccupied && after != VoxelState::kOccupied) freed->push_back(v);
  }
}

// Brute force: distance to the nearest occupied voxel, capped.
double BruteForce(const VoxelMap& map, const std::vector<Eigen::Vector3i>& occupied, const Eigen::Vector3i& v,
                  double cap) {
  double best = cap;
  for (const auto& o : occupied) best = std::min(best, (o - v).cast<double>().norm() * map.resolution());
  return best;
}

struct Agreement {
  int64_t voxels = 0, exact = 0;
  double max_error = 0;
};

Agreement Compare(const VoxelMap& map, const Esdf& esdf) {
  const auto occupied = map.OccupiedVoxels();
  Agreement a;
  for (int z = 0; z < map.dims_vox().z(); ++z)
    for (int y = 0; y < map.dims_vox().y(); ++y)
      for (int x = 0; x < map.dims_vox().x(); ++x) {
        const Eigen::Vector3i v(x, y, z);
        const double truth = BruteForce(map, occupied, v, esdf.max_distance_m());
        const double got = esdf.VoxelDistance(v);
        ++a.voxels;
        if (std::abs(truth - got) < 1e-6) ++a.exact;
        a.max_error = std::max(a.max_error, std::abs(truth - got));
      }
  std::printf("ESDF vs brute force: %ld of %ld voxels exact, max error %.4f m\n", static_cast<long>(a.exact),
              static_cast<long>(a.voxels), a.max_error);
  return a;
}

class EsdfTest : public ::testing::Test {
 protected:
  void SetUp() override {
    VoxelMapOptions o;
    o.bounds_m = Bounds3d(Eigen::Vector3d(0, 0, 0), Eigen::Vector3d(2.4, 2.4, 1.6));
    map_ = std::make_unique<VoxelMap>(VoxelMap::Create(o).value());
    EsdfOptions eo;
    eo.max_distance_m = 0.8;
    esdf_ = Esdf::Create(map_.get(), eo).value();
  }
  std::unique_ptr<VoxelMap> map_;
  std::unique_ptr<Esdf> esdf_;
};

TEST_F(EsdfTest, EmptyMapIsFarEverywhere) {
  esdf_->Rebuild();
  EXPECT_EQ(esdf_->VoxelDistance(Eigen::Vector3i(3, 3, 3)), 0.8);
  EXPECT_EQ(esdf_->Distance(Eigen::Vector3d(1, 1, 1)), 0.8);
}

TEST_F(EsdfTest, MatchesBruteForceAfterInsertionsAndRemovals) {
  std::mt19937 rng(7);
  std::vector<Eigen::Vector3i> occ, freed, all;
  for (int i = 0; i < 40; ++i) {
    const Eigen::Vector3i v(rng() % 24, rng() % 24, rng() % 16);
    Set(map_.get(), v, true, &occ, &freed);
    all.push_back(v);
  }
  // A wall, so that removals leave large regions to re-seed.
  for (int y = 0; y < 24; ++y)
    for (int z = 0; z < 16; ++z) Set(map_.get(), Eigen::Vector3i(12, y, z), true, &occ, &freed);
  esdf_->Update(occ, freed);
  Agreement a = Compare(*map_, *esdf_);
  EXPECT_GE(a.exact, a.voxels * 995 / 1000) << a.exact << " of " << a.voxels;
  EXPECT_LT(a.max_error, 0.05) << "more than half a voxel off";

  occ.clear();
  freed.clear();
  for (int i = 0; i < 20; ++i) Set(map_.get(), all[i], false, &occ, &freed);
  for (int y = 0; y < 24; y += 2)
    for (int z = 0; z < 16; ++z) Set(map_.get(), Eigen::Vector3i(12, y, z), false, &occ, &freed);
  ASSERT_FALSE(freed.empty());
  const EsdfUpdateStats stats = esdf_->Update(occ, freed);
  EXPECT_EQ(stats.removed, static_cast<int64_t>(freed.size()));
  a = Compare(*map_, *esdf_);
  EXPECT_GE(a.exact, a.voxels * 995 / 1000) << a.exact << " of " << a.voxels;
  EXPECT_LT(a.max_error, 0.05);

  // The incremental result equals a rebuild from scratch... to the same tolerance.
  esdf_->Rebuild();
  const Agreement rebuilt = Compare(*map_, *esdf_);
  EXPECT_GE(rebuilt.exact, rebuilt.voxels * 995 / 1000);
}

TEST_F(EsdfTest, InterpolatedDistanceAndGradientNearAWall) {
  std::vector<Eigen::Vector3i> occ, freed;
  for (int y = 0; y < 24; ++y)
    for (int z = 0; z < 16; ++z) Set(map_.get(), Eigen::Vector3i(5, y, z), true, &occ, &freed);
  esdf_->Update(occ, freed);
  // The wall's voxel centres are at x = 0.55; at x = 0.9 the distance is 0.35 m.
  Eigen::Vector3d gradient;
  const double d = esdf_->Distance(Eigen::Vector3d(0.9, 1.2, 0.8), &gradient);
  EXPECT_NEAR(d, 0.35, 1e-9);
  EXPECT_NEAR(gradient.x(), 1.0, 1e-9);
  EXPECT_NEAR(gradient.y(), 0.0, 1e-9);
  Eigen::Vector3i closest;
  ASSERT_TRUE(esdf_->ClosestObstacle(Eigen::Vector3i(9, 7, 7), &closest));
  EXPECT_EQ(closest, Eigen::Vector3i(5, 7, 7));
}

}  // namespace
}  // namespace predrecon
