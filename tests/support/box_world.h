// A small known world for planner tests: a 16 x 16 x 8 m map at 0.1 m,
// observed free, with a 6 x 4 x 3 m box building at [5, 11] x [6, 10] x
// [0, 3] (its shell occupied, its inside unknown), and the map's ESDF.
#pragma once

#include <memory>

#include <Eigen/Core>

#include "core/esdf.h"
#include "core/voxel_map.h"

namespace predrecon::testing {

struct BoxWorld {
  static constexpr float kX0 = 5, kX1 = 11, kY0 = 6, kY1 = 10, kZ1 = 3;
  std::unique_ptr<VoxelMap> map;
  std::unique_ptr<Esdf> esdf;
  // Whether `p` is inside the box (its shell included).
  static bool Inside(const Eigen::Vector3d& p) {
    return p.x() > kX0 && p.x() < kX1 && p.y() > kY0 && p.y() < kY1 && p.z() < kZ1;
  }
};

BoxWorld MakeBoxWorld();

}  // namespace predrecon::testing
