// Valid requests and small map snapshots for tests; each test breaks one field.
#pragma once

#include "core/snapshot_codec.h"
#include "predrecon/v1/planner.pb.h"
#include "predrecon/v1/spm.pb.h"

namespace predrecon::testing {

// A 16 x 16 x 8 grid at 0.1 m: a free slab with an occupied floor at z = 0.
SnapshotContent SmallMapContent();
v1::VoxelMapSnapshot SmallSnapshot();

// A cloud of `n` points on a line, with unit normals when asked.
v1::PointCloud LineCloud(int n, bool with_normals = false);

v1::PredictRequest ValidPredictRequest();
v1::PlanRequest ValidPlanRequest();

}  // namespace predrecon::testing
