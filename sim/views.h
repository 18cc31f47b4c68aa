// Camera poses for looking at a scene: a look-at pose and the overview
// views (top, side, oblique) that frame a building's bounds.
//
// Frames: T_W_C maps optical camera-frame points (core/camera.h: x right,
// y down, z forward) into the world frame W (z up, metres).
#pragma once

#include <string>
#include <vector>

#include <Eigen/Core>
#include <Eigen/Geometry>

#include "core/camera.h"
#include "core/geometry.h"

namespace predrecon::sim {

// Camera at `eye_W` looking at `target_W`, image "up" towards +z (towards
// +y when looking straight down or up). Precondition: eye != target.
Eigen::Isometry3d LookAt(const Eigen::Vector3d& eye_W, const Eigen::Vector3d& target_W);

struct NamedView {
  std::string name;
  Eigen::Isometry3d T_W_C;
};

// "top" (straight down), "side" (from -y, level with the centre) and
// "oblique" (from the front-left, 35 degrees up) views at a distance that
// keeps the whole of `bounds` (its bounding sphere) inside `camera`'s field
// of view.
std::vector<NamedView> OverviewViews(const Bounds3d& bounds, const PinholeCamera& camera);

}  // namespace predrecon::sim
