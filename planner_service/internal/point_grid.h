// A uniform grid over a point set for radius queries (planner internals).
#pragma once

#include <cstdint>
#include <vector>

#include <Eigen/Core>

#include "absl/container/flat_hash_map.h"

namespace predrecon::planner::internal {

// Buckets points in cubes of `cell` metres. Borrows `points`.
class PointGrid {
 public:
  PointGrid(const std::vector<Eigen::Vector3f>& points, float cell) : points_(points), cell_(cell) {
    for (uint32_t i = 0; i < points.size(); ++i) cells_[Key(Cell(points[i]))].push_back(i);
  }
  template <typename F>
  void ForEachWithin(const Eigen::Vector3f& p, float radius, F&& f) const {
    const Eigen::Vector3i lo = Cell(p - Eigen::Vector3f::Constant(radius));
    const Eigen::Vector3i hi = Cell(p + Eigen::Vector3f::Constant(radius));
    const float r2 = radius * radius;
    for (int z = lo.z(); z <= hi.z(); ++z)
      for (int y = lo.y(); y <= hi.y(); ++y)
        for (int x = lo.x(); x <= hi.x(); ++x) {
          auto it = cells_.find(Key({x, y, z}));
          if (it == cells_.end()) continue;
          for (uint32_t i : it->second)
            if ((points_[i] - p).squaredNorm() <= r2) f(i);
        }
  }

 private:
  Eigen::Vector3i Cell(const Eigen::Vector3f& p) const { return (p / cell_).array().floor().cast<int>(); }
  static int64_t Key(const Eigen::Vector3i& c) {
    return (int64_t{c.x() & 0x1fffff} << 42) | (int64_t{c.y() & 0x1fffff} << 21) | int64_t{c.z() & 0x1fffff};
  }
  const std::vector<Eigen::Vector3f>& points_;
  float cell_;
  absl::flat_hash_map<int64_t, std::vector<uint32_t>> cells_;
};


}  // namespace predrecon::planner::internal
