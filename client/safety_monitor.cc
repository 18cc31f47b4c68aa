#include "client/safety_monitor.h"

#include <algorithm>
#include <cmath>

namespace predrecon::client {
namespace {

// The nearest occupied voxel centre within `clearance_m` of `p`, if any.
std::optional<Eigen::Vector3d> OccupiedNear(const VoxelMap& map, const Eigen::Vector3d& p, double clearance_m) {
  const int r = static_cast<int>(std::ceil(clearance_m / map.resolution()));
  const Eigen::Vector3i c = map.VoxelIndex(p);
  std::optional<Eigen::Vector3d> nearest;
  double best = clearance_m;
  for (int dz = -r; dz <= r; ++dz)
    for (int dy = -r; dy <= r; ++dy)
      for (int dx = -r; dx <= r; ++dx) {
        const Eigen::Vector3i v = c + Eigen::Vector3i(dx, dy, dz);
        if (!map.InMap(v) || !map.IsOccupied(v)) continue;
        const Eigen::Vector3d centre = map.VoxelCenter(v);
        const double d = (centre - p).norm();
        if (d < best) {
          best = d;
          nearest = centre;
        }
      }
  return nearest;
}

}  // namespace

std::optional<Hazard> FirstHazard(const VoxelMap& map, const std::function<Eigen::Vector3d(double)>& position_at,
                                  double from_s, double to_s, const SafetyCheckOptions& options) {
  if (!(to_s >= from_s) || !(options.step_s > 0)) return std::nullopt;
  const int steps = static_cast<int>(std::ceil((to_s - from_s) / options.step_s));
  for (int i = 0; i <= steps; ++i) {
    const double t = std::min(to_s, from_s + i * options.step_s);
    const Eigen::Vector3d p = position_at(t);
    if (std::optional<Eigen::Vector3d> obstacle = OccupiedNear(map, p, options.clearance_m)) {
      return Hazard{t, p, *obstacle};
    }
  }
  return std::nullopt;
}

Eigen::Vector3d StoppingPoint(const Eigen::Vector3d& position_m, const Eigen::Vector3d& velocity_mps, double a_max_mps2) {
  const double speed = velocity_mps.norm();
  if (speed < 1e-9 || !(a_max_mps2 > 0)) return position_m;
  return position_m + velocity_mps * (speed / (2.0 * a_max_mps2));
}

}  // namespace predrecon::client
