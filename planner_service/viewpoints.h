// Coverage viewpoints for surface clusters (Section V-A of the paper): dual
// sampling of 4-DoF viewpoints in a fan-shaped cylinder around each
// cluster's normal, and the surface visibility ratio r(v, s) of Eq. (4):
// the share of the cluster's points that a viewpoint sees, inside the
// capture camera's frustum and range and not occluded by the map.
//
// Thread-safety: pure functions over borrowed, read-only map and ESDF.
#pragma once

#include <cstdint>
#include <functional>
#include <vector>

#include "absl/status/status.h"
#include "core/camera.h"
#include "core/esdf.h"
#include "core/voxel_map.h"
#include "planner_service/clustering.h"

namespace predrecon::planner {

struct ViewpointOptions {
  // The fan-shaped cylinder: distance from the cluster centroid along the
  // horizontal part of its normal, the fan's half-angle about it, and the
  // height band above/below the centroid.
  double radius_min_m = 3.5;
  double radius_max_m = 6.5;
  double fan_half_angle_rad = 45.0 * M_PI / 180.0;
  double height_min_m = -2.0;
  double height_max_m = 4.0;
  // Samples per dimension: radius x angle x height (dual sampling: each
  // position then takes the yaw that centres the cluster).
  int radius_samples = 3;
  int angle_samples = 5;
  int height_samples = 4;
  // Where a viewpoint may be.
  double clearance_m = 0.8;
  double min_height_m = 1.0;
  Bounds3d flight_bounds_m = Bounds3d(Eigen::Vector3d(-22.5, -22.5, 0.0), Eigen::Vector3d(22.5, 22.5, 23.0));
  // Surface points within this distance of the end of a sight line do not
  // occlude it (the point's own voxel and its neighbours).
  double occlusion_tolerance_m = 0.25;
  // Views that add nothing: candidates within avoid_radius_m and
  // avoid_yaw_rad of one of these poses (where the drone is, and the views it
  // has already flown to: their images are taken) are not viewpoints;
  // avoid_radius_m 0 turns it off.
  std::vector<Pose4> avoid_poses;
  double avoid_radius_m = 0.0;
  double avoid_yaw_rad = 0.0;
  // When the fan-shaped cylinder has no admissible candidate (a narrow
  // block, a courtyard, a wall near the bounds), a relaxed one: radii from
  // relaxed_radius_min_m up to radius_min_m and a fan of relaxed_fan_half_angle_rad.
  double relaxed_radius_min_m = 1.5;
  double relaxed_fan_half_angle_rad = 80.0 * M_PI / 180.0;
  absl::Status Validate() const;
};

struct ScoredViewpoint {
  Pose4 pose;
  double visibility_ratio = 0.0;  // r(v, s) in [0, 1]
};

// Whether `v` lies within `radius_m` and `yaw_rad` of `taken`: no new view.
bool SameView(const Pose4& v, const Pose4& taken, double radius_m, double yaw_rad);

class ViewpointSampler {
 public:
  // Borrows everything; `camera` is the capture camera, mounted with `pitch_rad`.
  // `internal` (optional) is the internal space S_I: no viewpoint inside it.
  // `occluder` (optional, cheap: called once per voxel along every sight line) blocks sight
  // lines besides the map's occupied voxels, e.g. the predicted surface.
  ViewpointSampler(const VoxelMap* map, const Esdf* esdf, PinholeCamera camera, double pitch_rad,
                   ViewpointOptions options, std::function<bool(const Eigen::Vector3d&)> internal = {},
                   std::function<bool(const Eigen::Vector3d&)> occluder = {});

  // Whether a drone may be at `p` (in bounds, high enough, free with clearance, not in S_I).
  bool Admissible(const Eigen::Vector3d& p) const;
  // Whether `v` is within avoid_radius_m and avoid_yaw_rad of one of the
  // options' avoid_poses: a view already taken.
  bool Taken(const Pose4& v) const;
  // r(v, s): the visible share of `points`.
  double VisibilityRatio(const Pose4& v, const std::vector<Eigen::Vector3f>& points) const;
  bool Visible(const Pose4& v, const Eigen::Isometry3d& T_C_W, const Eigen::Vector3f& point) const;

  // Samples the cluster's fan-shaped cylinder and returns the admissible
  // viewpoints, best visibility first (ties by distance to the ideal radius).
  std::vector<ScoredViewpoint> Sample(const SurfaceClusterInfo& cluster, const std::vector<Eigen::Vector3f>& points) const;
  // The first of Sample(): the same viewpoint and ratio, false when none is
  // admissible. Faster: a candidate whose points inside the frustum (or the
  // ones still to check) cannot beat the best so far skips its sight lines.
  bool Best(const SurfaceClusterInfo& cluster, const std::vector<Eigen::Vector3f>& points, ScoredViewpoint* best) const;

 private:
  bool LineOfSight(const Eigen::Vector3d& from, const Eigen::Vector3d& to) const;
  // Inside the frustum and the camera's range (Visible without the sight line).
  bool InView(const Eigen::Isometry3d& T_C_W, const Eigen::Vector3f& point) const;
  // The admissible candidates of the cluster's fan-shaped cylinder, in
  // sampling order; the relaxed cylinder's when none is admissible.
  std::vector<Pose4> Candidates(const SurfaceClusterInfo& cluster) const;
  std::vector<Pose4> CandidatesIn(const SurfaceClusterInfo& cluster, double radius_min_m, double radius_max_m,
                                  double fan_half_angle_rad) const;

  const VoxelMap* map_;
  const Esdf* esdf_;
  PinholeCamera camera_;
  double pitch_rad_;
  ViewpointOptions options_;
  std::function<bool(const Eigen::Vector3d&)> internal_;
  std::function<bool(const Eigen::Vector3d&)> occluder_;
};

}  // namespace predrecon::planner
