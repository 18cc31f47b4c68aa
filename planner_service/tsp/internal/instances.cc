// Instance generators for tests and benchmarks (see instances.h).
#include "planner_service/tsp/internal/instances.h"

#include <algorithm>
#include <cmath>
#include <vector>

#include "Eigen/Geometry"
#include "planner_service/tsp/internal/random.h"

namespace predrecon::planner::internal {

Eigen::MatrixXd RandomCostMatrix(int n, RandomCostKind kind, uint64_t seed) {
  SplitMix64 rng(seed);
  Eigen::MatrixXd c = Eigen::MatrixXd::Zero(n, n);
  std::vector<Eigen::Vector2d> points(n);
  for (auto& p : points) p = Eigen::Vector2d(rng.UniformDouble() * 100.0, rng.UniformDouble() * 100.0);
  for (int i = 0; i < n; ++i) {
    for (int j = 0; j < n; ++j) {
      if (i == j) continue;
      switch (kind) {
        case RandomCostKind::kUniform:
          c(i, j) = rng.UniformDouble() * 100.0;
          break;
        case RandomCostKind::kFewValues:
          c(i, j) = static_cast<double>(rng.Uniform(5));
          break;
        case RandomCostKind::kMetricPlusSkew:
          c(i, j) = (points[i] - points[j]).norm() + rng.UniformDouble() * 10.0;
          break;
      }
    }
  }
  return c;
}

Eigen::MatrixXd PlannerLikeCostMatrix(int n, uint64_t seed) {
  constexpr double kPi = 3.14159265358979323846;
  constexpr double kSpeedMps = 0.85;
  constexpr double kYawRateRadps = 0.5;
  SplitMix64 rng(seed);
  std::vector<Eigen::Vector3d> p(n);
  std::vector<double> yaw(n);
  for (int i = 0; i < n; ++i) {
    p[i] = Eigen::Vector3d(rng.UniformDouble() * 60.0, rng.UniformDouble() * 60.0, 2.0 + rng.UniformDouble() * 18.0);
    yaw[i] = (rng.UniformDouble() * 2.0 - 1.0) * kPi;
  }
  const Eigen::Vector3d last_direction = Eigen::Vector3d(1.0, 0.3, 0.0).normalized();
  Eigen::MatrixXd c = Eigen::MatrixXd::Zero(n, n);
  for (int i = 0; i < n; ++i) {
    for (int j = 1; j < n; ++j) {
      if (i == j) continue;
      double dyaw = std::fabs(yaw[i] - yaw[j]);
      if (dyaw > kPi) dyaw = 2.0 * kPi - dyaw;
      double cost = (p[i] - p[j]).norm() / kSpeedMps + dyaw / kYawRateRadps + rng.UniformDouble() * 0.5;
      if (i == 0) {
        const Eigen::Vector3d d = p[j] - p[0];
        const double cos_angle = d.norm() > 0.0 ? std::clamp(d.normalized().dot(last_direction), -1.0, 1.0) : 1.0;
        cost += 5.0 * std::acos(cos_angle);
      }
      c(i, j) = cost;
    }
  }
  return c;
}

}  // namespace predrecon::planner::internal
