// Look-at and overview camera poses.
#include "sim/views.h"

#include <algorithm>
#include <cmath>

namespace predrecon::sim {

Eigen::Isometry3d LookAt(const Eigen::Vector3d& eye_W, const Eigen::Vector3d& target_W) {
  const Eigen::Vector3d z = (target_W - eye_W).normalized();
  Eigen::Vector3d up = Eigen::Vector3d::UnitZ();
  if (std::abs(z.dot(up)) > 0.999) up = Eigen::Vector3d(0, z.z() < 0 ? 1.0 : -1.0, 0);
  const Eigen::Vector3d x = z.cross(up).normalized();  // right
  const Eigen::Vector3d y = z.cross(x);                // down
  Eigen::Isometry3d T = Eigen::Isometry3d::Identity();
  T.linear().col(0) = x;
  T.linear().col(1) = y;
  T.linear().col(2) = z;
  T.translation() = eye_W;
  return T;
}

std::vector<NamedView> OverviewViews(const Bounds3d& bounds, const PinholeCamera& camera) {
  const Eigen::Vector3d c = bounds.center();
  const double r = 0.5 * bounds.diagonal().norm();
  const double half_fov = std::min(std::atan(0.5 * camera.width_px / camera.fx),
                                   std::atan(0.5 * camera.height_px / camera.fy));
  const double d = 1.05 * r / std::sin(half_fov);
  const double el = 35.0 * M_PI / 180.0, az = -125.0 * M_PI / 180.0;
  const Eigen::Vector3d oblique(std::cos(el) * std::cos(az), std::cos(el) * std::sin(az), std::sin(el));
  return {{"top", LookAt(c + Eigen::Vector3d(0, 0, d), c)},
          {"side", LookAt(c + Eigen::Vector3d(0, -d, 0), c)},
          {"oblique", LookAt(c + d * oblique, c)}};
}

}  // namespace predrecon::sim
