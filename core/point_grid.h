// A uniform grid over a point set for radius queries (the planner's
// clustering and normals, the SPM's completion metrics).
#pragma once

#include <cstdint>
#include <vector>

#include <Eigen/Core>

#include "absl/container/flat_hash_map.h"

namespace predrecon {

// Buckets points in cubes of `cell` metres. Borrows `points`.
class PointGrid {
 public:
  PointGrid(const std::vector<Eigen::Vector3f>& points, float cell) : points_(points), cell_(cell) {
    for (uint32_t i = 0; i < points.size(); ++i) cells_[Key(Cell(points[i]))].push_back(i);
  }
  // Whether any point lies within `radius` of p (its square taken in double,
  // then rounded once).
  bool AnyWithin(const Eigen::Vector3f& p, double radius) const {
    bool any = false;
    Visit(p, static_cast<float>(radius), static_cast<float>(radius * radius), [&](uint32_t) {
      any = true;
      return false;
    });
    return any;
  }
  template <typename F>
  void ForEachWithin(const Eigen::Vector3f& p, float radius, F&& f) const {
    Visit(p, radius, radius * radius, [&](uint32_t i) {
      f(i);
      return true;
    });
  }

 private:
  // Calls f(i) for each point within sqrt(r2) of p, in the cells `radius` around it, until f returns false.
  template <typename F>
  void Visit(const Eigen::Vector3f& p, float radius, float r2, F&& f) const {
    const Eigen::Vector3i lo = Cell(p - Eigen::Vector3f::Constant(radius));
    const Eigen::Vector3i hi = Cell(p + Eigen::Vector3f::Constant(radius));
    for (int z = lo.z(); z <= hi.z(); ++z)
      for (int y = lo.y(); y <= hi.y(); ++y)
        for (int x = lo.x(); x <= hi.x(); ++x) {
          auto it = cells_.find(Key({x, y, z}));
          if (it == cells_.end()) continue;
          for (uint32_t i : it->second)
            if ((points_[i] - p).squaredNorm() <= r2 && !f(i)) return;
        }
  }
  Eigen::Vector3i Cell(const Eigen::Vector3f& p) const { return (p / cell_).array().floor().cast<int>(); }
  static int64_t Key(const Eigen::Vector3i& c) {
    return (int64_t{c.x() & 0x1fffff} << 42) | (int64_t{c.y() & 0x1fffff} << 21) | int64_t{c.z() & 0x1fffff};
  }
  const std::vector<Eigen::Vector3f>& points_;
  float cell_;
  absl::flat_hash_map<int64_t, std::vector<uint32_t>> cells_;
};

}  // namespace predrecon
