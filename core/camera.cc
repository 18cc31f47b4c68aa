#include <algorithm>
#include "core/camera.h"

#include <cmath>

#include "predrecon/v1/planner.pb.h"

namespace predrecon {

PinholeCamera PinholeCamera::FromFov(int width_px, int height_px, double hfov_rad, double vfov_rad,
                                     double min_range_m, double max_range_m) {
  PinholeCamera c;
  c.width_px = width_px;
  c.height_px = height_px;
  c.fx = 0.5 * width_px / std::tan(0.5 * hfov_rad);
  c.fy = 0.5 * height_px / std::tan(0.5 * vfov_rad);
  c.cx = 0.5 * width_px;
  c.cy = 0.5 * height_px;
  c.min_range_m = min_range_m;
  c.max_range_m = max_range_m;
  return c;
}

PinholeCamera PinholeCamera::FromProto(const v1::CameraModel& m) {
  return FromFov(static_cast<int>(m.width_px()), static_cast<int>(m.height_px()), m.hfov_rad(), m.vfov_rad(),
                 m.min_range_m(), m.max_range_m());
}

bool PinholeCamera::Project(const Eigen::Vector3d& p_C, Eigen::Vector2d* uv) const {
  if (p_C.z() <= 1e-9) return false;
  const double u = fx * p_C.x() / p_C.z() + cx;
  const double v = fy * p_C.y() / p_C.z() + cy;
  if (u < 0 || v < 0 || u >= width_px || v >= height_px) return false;
  *uv = {u, v};
  return true;
}

Eigen::Isometry3d CameraPoseInWorld(const Pose4& pose, double pitch_rad) {
  // Body -> world: yaw about z, then pitch about the body's y axis (nose up for pitch > 0).
  const Eigen::Matrix3d R_W_B = (Eigen::AngleAxisd(pose.yaw_rad, Eigen::Vector3d::UnitZ()) *
                                 Eigen::AngleAxisd(-pitch_rad, Eigen::Vector3d::UnitY()))
                                    .toRotationMatrix();
  // Optical axes in the body frame: x_C = -y_B (right), y_C = -z_B (down), z_C = x_B (forward).
  Eigen::Matrix3d R_B_C;
  R_B_C.col(0) = -Eigen::Vector3d::UnitY();
  R_B_C.col(1) = -Eigen::Vector3d::UnitZ();
  R_B_C.col(2) = Eigen::Vector3d::UnitX();
  Eigen::Isometry3d T_W_C = Eigen::Isometry3d::Identity();
  T_W_C.linear() = R_W_B * R_B_C;
  T_W_C.translation() = pose.position_m;
  return T_W_C;
}

double LowestViewableNormalZ(double pitch_rad, double vfov_rad, double max_incidence_rad) {
  // Directions from the surface back to the camera rise at least
  // -(pitch + vfov / 2); the normal may be max_incidence_rad below that.
  const double lowest = -(pitch_rad + 0.5 * vfov_rad) - max_incidence_rad;
  return lowest <= -0.5 * M_PI ? -1.0 : std::sin(std::min(lowest, 0.5 * M_PI));
}

}  // namespace predrecon
