#include "planner_service/clustering.h"

#include <algorithm>
#include <cmath>

#include "core/point_grid.h"

namespace predrecon::planner {

absl::Status ClusteringOptions::Validate() const {
  if (!(neighbour_radius_m > 0)) return absl::InvalidArgumentError("neighbour_radius_m: must be > 0");
  if (!(normal_angle_rad > 0 && normal_angle_rad <= M_PI)) {
    return absl::InvalidArgumentError("normal_angle_rad: must be in (0, pi]");
  }
  if (!(max_extent_m > 0)) return absl::InvalidArgumentError("max_extent_m: must be > 0");
  if (min_points < 1) return absl::InvalidArgumentError("min_points: must be >= 1");
  if (max_clusters < 1) return absl::InvalidArgumentError("max_clusters: must be >= 1");
  return absl::OkStatus();
}

std::vector<SurfaceClusterInfo> ClusterSurface(const std::vector<UncoveredPoint>& points,
                                               const ClusteringOptions& options) {
  std::vector<Eigen::Vector3f> positions(points.size());
  for (std::size_t i = 0; i < points.size(); ++i) positions[i] = points[i].position_m;
  const PointGrid grid(positions, static_cast<float>(options.neighbour_radius_m));
  const float cos_max = static_cast<float>(std::cos(options.normal_angle_rad));
  const float extent2 = static_cast<float>(options.max_extent_m * options.max_extent_m);
  std::vector<int32_t> label(points.size(), -1);
  std::vector<SurfaceClusterInfo> clusters;
  std::vector<uint32_t> frontier;
  for (uint32_t seed = 0; seed < points.size(); ++seed) {
    if (label[seed] >= 0) continue;
    const int32_t id = static_cast<int32_t>(clusters.size());
    SurfaceClusterInfo cluster;
    label[seed] = id;
    frontier.assign(1, seed);
    while (!frontier.empty()) {
      const uint32_t i = frontier.back();
      frontier.pop_back();
      cluster.members.push_back(i);
      grid.ForEachWithin(positions[i], static_cast<float>(options.neighbour_radius_m), [&](uint32_t j) {
        if (label[j] >= 0) return;
        if ((positions[j] - positions[seed]).squaredNorm() > extent2) return;
        const Eigen::Vector3f &ni = points[i].normal, &nj = points[j].normal;
        const bool both_known = ni.squaredNorm() > 0 && nj.squaredNorm() > 0;
        if (both_known && ni.dot(nj) < cos_max) return;
        label[j] = id;
        frontier.push_back(j);
      });
    }
    std::sort(cluster.members.begin(), cluster.members.end());
    clusters.push_back(std::move(cluster));
  }
  // Summaries; drop the small ones.
  std::vector<SurfaceClusterInfo> kept;
  for (SurfaceClusterInfo& c : clusters) {
    if (static_cast<int>(c.members.size()) < options.min_points) continue;
    Eigen::Vector3f sum = Eigen::Vector3f::Zero(), nsum = Eigen::Vector3f::Zero();
    for (uint32_t i : c.members) {
      sum += positions[i];
      nsum += points[i].normal;
    }
    c.centroid_m = sum / static_cast<float>(c.members.size());
    c.normal = nsum.squaredNorm() > 1e-12f ? nsum.normalized() : Eigen::Vector3f::Zero();
    for (uint32_t i : c.members) c.radius_m = std::max(c.radius_m, (positions[i] - c.centroid_m).norm());
    kept.push_back(std::move(c));
  }
  if (static_cast<int>(kept.size()) > options.max_clusters) {
    std::stable_sort(kept.begin(), kept.end(), [](const SurfaceClusterInfo& a, const SurfaceClusterInfo& b) {
      return a.members.size() > b.members.size();
    });
    kept.resize(options.max_clusters);
  }
  return kept;
}

}  // namespace predrecon::planner
