// Clusters of uncovered surface (Section V-A of the paper: "a clustering
// approach based on Euclidean distance and normal ... to extract N_G
// clusters to be visited"). Region growing: a point joins a neighbour's
// cluster when it lies within `neighbour_radius_m` of it, their normals
// differ by less than `normal_angle_rad`, and it stays within
// `max_extent_m` of the cluster's seed, so one viewpoint can see a cluster.
// Clusters smaller than `min_points` are dropped (noise); when more than
// `max_clusters` remain, the smallest go.
//
// Deterministic: seeds are taken in input order. Thread-safety: a pure
// function.
#pragma once

#include <cstdint>
#include <vector>

#include "absl/status/status.h"
#include "planner_service/uncovered.h"

namespace predrecon::planner {

struct ClusteringOptions {
  double neighbour_radius_m = 0.3;
  double normal_angle_rad = 30.0 * M_PI / 180.0;
  double max_extent_m = 2.5;
  int min_points = 10;
  int max_clusters = 400;
  absl::Status Validate() const;
};

struct SurfaceClusterInfo {
  std::vector<uint32_t> members;  // indices into the clustered points
  Eigen::Vector3f centroid_m = Eigen::Vector3f::Zero();
  Eigen::Vector3f normal = Eigen::Vector3f::Zero();  // mean outward normal, unit
  float radius_m = 0;                                 // largest member distance from the centroid
};

std::vector<SurfaceClusterInfo> ClusterSurface(const std::vector<UncoveredPoint>& points,
                                               const ClusteringOptions& options);

}  // namespace predrecon::planner
