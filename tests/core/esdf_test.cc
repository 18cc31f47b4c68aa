#include "core/esdf.h"

#include <algorithm>
#include <cmath>
#include <cstdio>
#include <limits>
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

// A diverged optimiser step asks for the distance far outside the map, or at
// NaN (the trajectory optimiser on a PlanRequest with max_velocity_mps = 1e-260,
// found by fuzz_plan_request): the cap, no gradient, and no int cast of a
// coordinate beyond int's range (undefined behaviour, caught by UBSan).
TEST_F(EsdfTest, FarAwayAndNonFinitePointsAreAtTheCapWithNoGradient) {
  std::vector<Eigen::Vector3i> occ, freed;
  for (int y = 0; y < 24; ++y)
    for (int z = 0; z < 16; ++z) Set(map_.get(), Eigen::Vector3i(0, y, z), true, &occ, &freed);
  esdf_->Update(occ, freed);
  const double nan = std::numeric_limits<double>::quiet_NaN();
  for (const Eigen::Vector3d& p : {Eigen::Vector3d(-4.58e11, 1, 1), Eigen::Vector3d(1, 3e300, 1),
                                   Eigen::Vector3d(nan, 1, 1), Eigen::Vector3d(-0.2, 1, 1)}) {
    Eigen::Vector3d gradient = Eigen::Vector3d::Constant(7);
    EXPECT_EQ(esdf_->Distance(p, &gradient), 0.8) << p.transpose();
    EXPECT_EQ(gradient, Eigen::Vector3d::Zero()) << p.transpose();
    EXPECT_FALSE(map_->InMap(p)) << p.transpose();
  }
  // Within a voxel of the map the wall still pulls the distance below the cap.
  EXPECT_LT(esdf_->Distance(Eigen::Vector3d(-0.04, 1, 1)), 0.75);
}

}  // namespace
}  // namespace predrecon

namespace predrecon {
namespace {

// Exact capped distances for every voxel (x fastest), by going over every
// obstacle's neighbourhood out to the cap: the brute force of a larger map.
std::vector<double> SplatBruteForce(const VoxelMap& map, double cap_m) {
  const Eigen::Vector3i d = map.dims_vox();
  std::vector<double> truth(static_cast<std::size_t>(d.x()) * d.y() * d.z(), cap_m);
  const int r = static_cast<int>(std::ceil(cap_m / map.resolution()));
  for (const Eigen::Vector3i& o : map.OccupiedVoxels()) {
    for (int z = std::max(0, o.z() - r); z <= std::min(d.z() - 1, o.z() + r); ++z)
      for (int y = std::max(0, o.y() - r); y <= std::min(d.y() - 1, o.y() + r); ++y)
        for (int x = std::max(0, o.x() - r); x <= std::min(d.x() - 1, o.x() + r); ++x) {
          double& t = truth[x + static_cast<std::size_t>(d.x()) * (y + static_cast<std::size_t>(d.y()) * z)];
          t = std::min(t, (Eigen::Vector3i(x, y, z) - o).cast<double>().norm() * map.resolution());
        }
  }
  return truth;
}

// Every voxel against the brute force; also that a reported closest obstacle
// is occupied and at the reported distance.
Agreement CompareAll(const VoxelMap& map, const Esdf& esdf, const char* what) {
  const std::vector<double> truth = SplatBruteForce(map, esdf.max_distance_m());
  const Eigen::Vector3i d = map.dims_vox();
  Agreement a;
  int64_t bad_closest = 0;
  for (int z = 0; z < d.z(); ++z)
    for (int y = 0; y < d.y(); ++y)
      for (int x = 0; x < d.x(); ++x) {
        const Eigen::Vector3i v(x, y, z);
        const double got = esdf.VoxelDistance(v);
        const double err = std::abs(got - truth[x + static_cast<std::size_t>(d.x()) * (y + static_cast<std::size_t>(d.y()) * z)]);
        ++a.voxels;
        if (err < 1e-6) ++a.exact;
        a.max_error = std::max(a.max_error, err);
        Eigen::Vector3i c;
        if (esdf.ClosestObstacle(v, &c)) {
          if (!map.IsOccupied(c) || std::abs((c - v).cast<double>().norm() * map.resolution() - got) > 1e-6) ++bad_closest;
        } else if (got < esdf.max_distance_m()) {
          ++bad_closest;
        }
      }
  std::printf("%s: ESDF vs brute force: %ld of %ld voxels exact, max error %.4f m; %ld bad closest obstacles\n", what,
              static_cast<long>(a.exact), static_cast<long>(a.voxels), a.max_error, static_cast<long>(bad_closest));
  EXPECT_EQ(bad_closest, 0) << what;
  return a;
}

// Several hundred rounds of random insertions (scattered voxels, wall
// patches) and removals on a 64^3 map, applied incrementally, then checked
// voxel by voxel; then the same after a rebuild.
void RandomRounds(double max_distance_m, int rounds, uint32_t seed) {
  VoxelMapOptions o;
  o.bounds_m = Bounds3d(Eigen::Vector3d(0, 0, 0), Eigen::Vector3d(6.4, 6.4, 6.4));
  VoxelMap map = VoxelMap::Create(o).value();
  ASSERT_EQ(map.dims_vox(), Eigen::Vector3i(64, 64, 64));
  EsdfOptions eo;
  eo.max_distance_m = max_distance_m;
  std::unique_ptr<Esdf> esdf = Esdf::Create(&map, eo).value();
  std::mt19937 rng(seed);
  std::vector<Eigen::Vector3i> present;
  int64_t inserted = 0, removed = 0;
  for (int round = 0; round < rounds; ++round) {
    std::vector<Eigen::Vector3i> occ, freed;
    switch (rng() % 4) {
      case 0:
        for (int i = 0; i < 20; ++i) {
          const Eigen::Vector3i v(rng() % 64, rng() % 64, rng() % 64);
          Set(&map, v, true, &occ, &freed);
          present.push_back(v);
        }
        break;
      case 1: {
        const int axis = rng() % 3, at = rng() % 64, u0 = rng() % 57, w0 = rng() % 57;
        for (int u = u0; u < u0 + 8; ++u)
          for (int w = w0; w < w0 + 8; ++w) {
            Eigen::Vector3i v;
            v[axis] = at;
            v[(axis + 1) % 3] = u;
            v[(axis + 2) % 3] = w;
            Set(&map, v, true, &occ, &freed);
            present.push_back(v);
          }
        break;
      }
      default:
        for (int i = 0; i < 30 && !present.empty(); ++i) {
          const std::size_t k = rng() % present.size();
          Set(&map, present[k], false, &occ, &freed);
          present[k] = present.back();
          present.pop_back();
        }
    }
    const EsdfUpdateStats stats = esdf->Update(occ, freed);
    inserted += stats.inserted;
    removed += stats.removed;
  }
  ASSERT_GT(inserted, 1000);
  ASSERT_GT(removed, 1000);
  ASSERT_GT(map.occupied_count(), 500);
  Agreement a = CompareAll(map, *esdf, "after random rounds");
  EXPECT_EQ(a.exact, a.voxels);
  esdf->Rebuild();
  a = CompareAll(map, *esdf, "rebuilt");
  EXPECT_EQ(a.exact, a.voxels);
}

TEST(EsdfRandomTest, LargerMapMatchesBruteForceAfterRandomRounds) { RandomRounds(0.8, 400, 1); }

TEST(EsdfRandomTest, DefaultRangeMatchesBruteForceAfterRandomRounds) { RandomRounds(EsdfOptions().max_distance_m, 300, 2); }

// A range past 2048 voxels (the ESDF then compares float distances, as it
// always has) on a small map: every voxel is in range of every obstacle.
TEST(EsdfRandomTest, VeryLongRangeMatchesBruteForce) {
  VoxelMapOptions o;
  o.bounds_m = Bounds3d(Eigen::Vector3d(0, 0, 0), Eigen::Vector3d(2.4, 2.4, 1.6));
  VoxelMap map = VoxelMap::Create(o).value();
  EsdfOptions eo;
  eo.max_distance_m = 300.0;
  std::unique_ptr<Esdf> esdf = Esdf::Create(&map, eo).value();
  std::mt19937 rng(3);
  std::vector<Eigen::Vector3i> present;
  for (int round = 0; round < 30; ++round) {
    std::vector<Eigen::Vector3i> occ, freed;
    for (int i = 0; i < 3; ++i) {
      const Eigen::Vector3i v(rng() % 24, rng() % 24, rng() % 16);
      Set(&map, v, true, &occ, &freed);
      present.push_back(v);
    }
    if (round % 3 == 2) {
      for (int i = 0; i < 4 && !present.empty(); ++i) {
        const std::size_t k = rng() % present.size();
        Set(&map, present[k], false, &occ, &freed);
        present[k] = present.back();
        present.pop_back();
      }
    }
    esdf->Update(occ, freed);
  }
  Agreement a = CompareAll(map, *esdf, "300 m range");
  EXPECT_EQ(a.exact, a.voxels);
}

}  // namespace
}  // namespace predrecon
