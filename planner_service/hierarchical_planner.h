// The hierarchical planner of the paper (Section V), behind the Planner
// interface the service calls: per request, the map snapshot becomes a
// VoxelMap and an ESDF; GHPR on M_P gives the internal space S_I (no
// viewpoint in it or within the safety margin of it; sight lines stop at
// it); the uncovered surface (prediction + under-observed voxels; in
// exploration, the frontier) is clustered; each cluster gets its best
// viewpoint from the fan-shaped cylinder; the open ATSP over Upsilon_G orders
// them from the current pose; the local planner finds the MVS-aware path to
// the next best view. Every stage's time goes into the response.
//
// Thread-safe. With HierarchicalPlannerOptions::cache_drones > 0 it keeps,
// per drone, the last decoded map, its ESDF (brought up to date
// incrementally from the next snapshot) and the last S_I (drone_cache.h);
// the plans are the same as without.
#pragma once

#include <memory>

#include "planner_service/planner.h"

namespace predrecon::planner {

struct HierarchicalPlannerOptions {
  // Drones whose last decoded map, ESDF and internal space are kept (least
  // recently used out first); 0: none, every request from scratch. Each
  // costs about what its map and ESDF take (tens of MB on the 45 x 45 x 23 m
  // map at 0.1 m).
  int cache_drones = 4;
  // Threads for the viewpoint scoring of the clusters and the straight-line
  // checks of the cost matrix (the caller's among them); 1: all on the
  // caller's. The plans are the same whatever the count.
  int threads = 2;
};

// The defaults are the paper's where it gives them; PlanRequest.params
// overrides them per request.
std::unique_ptr<Planner> MakeHierarchicalPlanner(const HierarchicalPlannerOptions& options);
std::unique_ptr<Planner> MakeHierarchicalPlanner();

}  // namespace predrecon::planner
