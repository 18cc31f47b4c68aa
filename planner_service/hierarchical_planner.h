// The hierarchical planner of the paper (Section V), behind the Planner
// interface the service calls: per request, the map snapshot becomes a
// VoxelMap and an ESDF; the uncovered surface (prediction + under-observed
// voxels; in exploration, the frontier) is clustered; each cluster gets its
// best viewpoint from the fan-shaped cylinder; the open ATSP over Upsilon_G
// orders them from the current pose; the local planner finds the MVS-aware
// path to the next best view. Every stage's time goes into the response.
//
// Stateless and thread-safe: everything lives in the call.
#pragma once

#include <memory>

#include "planner_service/planner.h"

namespace predrecon::planner {

// The defaults are the paper's where it gives them; PlanRequest.params
// overrides them per request.
std::unique_ptr<Planner> MakeHierarchicalPlanner();

}  // namespace predrecon::planner
