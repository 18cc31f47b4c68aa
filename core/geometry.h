// Geometry types of the domain, on Eigen: what the algorithm libraries use in
// place of the wire messages (proto_convert.h converts between the two).
//
// Frame: the mission's world frame W, right-handed, z up, metres, yaw about +z.
#pragma once

#include <cmath>
#include <cstddef>
#include <vector>

#include <Eigen/Core>
#include <Eigen/Geometry>

namespace predrecon {

// The world limit: every position the API accepts (poses, bounds, point
// clouds, a map's extent) lies within this distance of the world origin on
// every axis. Missions are planned in a local frame around the building; a
// coordinate beyond it is a corrupt or hostile input, and algorithms that
// size grids or index cells by coordinates may rely on the limit.
inline constexpr double kWorldLimit_m = 1.0e4;

// floor(g) of a grid coordinate as a cell index, defined for any double: a
// coordinate beyond +-2^24 cells (far outside any grid within the world
// limit) or NaN comes back as -2^24 or 2^24, outside every grid, instead of
// the undefined behaviour of casting it to int.
// (Truncation less one below zero: the same as std::floor in range, and
// several times cheaper where the CPU baseline has no rounding instruction;
// ray walks call it for every voxel.)
inline Eigen::Vector3i FloorToCell(const Eigen::Vector3d& g) {
  constexpr double kMax = 1 << 24;
  Eigen::Vector3i c;
  for (int i = 0; i < 3; ++i) {
    const double x = g[i];
    if (x >= -kMax && x <= kMax) {
      const int t = static_cast<int>(x);
      c[i] = t - (x < t);
    } else {
      c[i] = x > 0 ? static_cast<int>(kMax) : -static_cast<int>(kMax);  // NaN: -kMax
    }
  }
  return c;
}

// The paper's 4-DoF pose (position and yaw) in the world frame.
struct Pose4 {
  Eigen::Vector3d position_m = Eigen::Vector3d::Zero();
  double yaw_rad = 0.0;  // normalised to (-pi, pi]
};

// Axis-aligned box in the world frame, metres.
using Bounds3d = Eigen::AlignedBox3d;

// A point set in the world frame: points in metres; normals empty or one
// unit vector per point.
struct PointCloud3f {
  std::vector<Eigen::Vector3f> points_m;
  std::vector<Eigen::Vector3f> normals;
  // Empty, or one per point in [0, 1] (v1::PointCloud.confidence_f32le).
  std::vector<float> confidence;

  std::size_t size() const { return points_m.size(); }
  bool empty() const { return points_m.empty(); }
  bool has_normals() const { return !normals.empty(); }
  bool has_confidence() const { return !confidence.empty(); }
};

// Maps any finite angle to (-pi, pi]. Non-finite input is returned unchanged
// (validation rejects it before it gets here).
inline double NormalizeAngle(double angle_rad) {
  if (!std::isfinite(angle_rad)) return angle_rad;
  double a = std::remainder(angle_rad, 2.0 * M_PI);  // in [-pi, pi]
  if (a <= -M_PI) a += 2.0 * M_PI;
  return a;
}

// Smallest absolute difference between two yaw angles, in [0, pi]; the yaw
// term of the paper's motion cost c_g (Eq. 5).
inline double YawDistance(double a_rad, double b_rad) {
  return std::abs(NormalizeAngle(a_rad - b_rad));
}

}  // namespace predrecon
