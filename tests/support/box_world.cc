#include "tests/support/box_world.h"

#include <vector>

namespace predrecon::testing {

BoxWorld MakeBoxWorld() {
  BoxWorld w;
  VoxelMapOptions o;
  o.bounds_m = Bounds3d(Eigen::Vector3d(0, 0, 0), Eigen::Vector3d(16, 16, 8));
  w.map = std::make_unique<VoxelMap>(VoxelMap::Create(o).value());
  std::vector<Eigen::Vector3i> occupied;
  VoxelState before, after;
  for (int z = 0; z < 80; ++z)
    for (int y = 0; y < 160; ++y)
      for (int x = 0; x < 160; ++x) {
        const Eigen::Vector3d c = w.map->VoxelCenter({x, y, z});
        if (!BoxWorld::Inside(c)) {
          for (int k = 0; k < 3; ++k) w.map->Update({x, y, z}, false, &before, &after);
          continue;
        }
        const bool shell = c.x() < BoxWorld::kX0 + 0.1 || c.x() > BoxWorld::kX1 - 0.1 ||
                           c.y() < BoxWorld::kY0 + 0.1 || c.y() > BoxWorld::kY1 - 0.1 || c.z() > BoxWorld::kZ1 - 0.1;
        if (!shell) continue;
        for (int k = 0; k < 3; ++k) w.map->Update({x, y, z}, true, &before, &after);
        occupied.push_back({x, y, z});
      }
  w.esdf = Esdf::Create(w.map.get()).value();
  w.esdf->Update(occupied, {});
  return w;
}

}  // namespace predrecon::testing
