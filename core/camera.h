// Pinhole cameras and depth frames, shared by the simulator (which renders
// them) and the map (which integrates them).
//
// Frames: the camera frame C is the optical one (COLMAP/OpenCV): x right,
// y down, z forward. The drone's body frame B has x forward, y left, z up;
// a 4-DoF pose is T_W_B = (position, Rz(yaw)); the camera is mounted at the
// body origin, pitched by `pitch_rad` (> 0 looks up). Pixel (col, row) has
// its centre at (col + 0.5, row + 0.5), COLMAP's convention, so a PINHOLE
// camera with these fx, fy, cx, cy describes the same images.
#pragma once

#include <cstdint>
#include <vector>

#include <Eigen/Core>
#include <Eigen/Geometry>

#include "core/geometry.h"

namespace predrecon {

namespace v1 {
class CameraModel;
}  // namespace v1

struct PinholeCamera {
  int width_px = 640;
  int height_px = 480;
  double fx = 554.26;  // focal lengths, pixels
  double fy = 554.26;
  double cx = 320.0;   // principal point, pixels
  double cy = 240.0;
  double min_range_m = 0.25;
  double max_range_m = 11.0;

  // fx = (width / 2) / tan(hfov / 2), and likewise fy; principal point at the image centre.
  static PinholeCamera FromFov(int width_px, int height_px, double hfov_rad, double vfov_rad,
                               double min_range_m, double max_range_m);
  static PinholeCamera FromProto(const v1::CameraModel& model);

  // Direction through pixel coordinates (u, v) in the camera frame, with z = 1.
  Eigen::Vector3d Ray(double u, double v) const { return {(u - cx) / fx, (v - cy) / fy, 1.0}; }
  // Projects a camera-frame point; false when behind the camera or outside the image.
  bool Project(const Eigen::Vector3d& p_C, Eigen::Vector2d* uv) const;
  int pixel_count() const { return width_px * height_px; }
};

// T_W_C of a camera with mounting pitch `pitch_rad` on a drone at `pose`.
Eigen::Isometry3d CameraPoseInWorld(const Pose4& pose, double pitch_rad = 0.0);

// A depth frame: z-depth along the optical axis per pixel, row-major,
// metres; 0 where no surface lies within the camera's range.
struct DepthFrame {
  PinholeCamera camera;
  Eigen::Isometry3d T_W_C = Eigen::Isometry3d::Identity();
  std::vector<float> depth_m;

  float at(int col, int row) const { return depth_m[static_cast<std::size_t>(row) * camera.width_px + col]; }
};

// The lowest normal z a capture camera can see at an incidence of at most
// max_incidence_rad: the camera's rays rise at most pitch + vfov / 2 above the
// horizon (yaw is free), so a surface facing further down than
// max_incidence_rad past that is seen only at a grazing angle, useless for
// multi-view stereo. In [-1, 1].
double LowestViewableNormalZ(double pitch_rad, double vfov_rad, double max_incidence_rad);
// The incidence bound the planner's unviewable-surface filter and the
// mission report's coverage_viewable share: 60 degrees off the normal.
inline constexpr double kMaxViewIncidence_rad = 60.0 * 3.14159265358979323846 / 180.0;

}  // namespace predrecon
