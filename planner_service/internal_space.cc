#include "planner_service/internal_space.h"

#include <cmath>

namespace predrecon::planner {

InternalSpace::InternalSpace(const std::vector<Eigen::Vector3f>& surface_m, double cell_m) : cell_(cell_m) {
  if (surface_m.empty()) return;
  lo_ = hi_ = surface_m.front().cast<double>();
  Eigen::Vector3d sum = Eigen::Vector3d::Zero();
  for (const Eigen::Vector3f& pf : surface_m) {
    const Eigen::Vector3d p = pf.cast<double>();
    lo_ = lo_.cwiseMin(p);
    hi_ = hi_.cwiseMax(p);
    sum += p;
    const Eigen::Vector3i c = Cell(p);
    for (int dz = -1; dz <= 1; ++dz)
      for (int dy = -1; dy <= 1; ++dy)
        for (int dx = -1; dx <= 1; ++dx) cells_.insert(Key(c + Eigen::Vector3i(dx, dy, dz)));
  }
  centroid_ = sum / static_cast<double>(surface_m.size());
}

bool InternalSpace::OnSurface(const Eigen::Vector3d& p_m) const {
  return !cells_.empty() && cells_.contains(Key(Cell(p_m)));
}

bool InternalSpace::Contains(const Eigen::Vector3d& p_m) const {
  if (cells_.empty()) return false;
  if ((p_m.array() < lo_.array()).any() || (p_m.array() > hi_.array()).any()) return false;
  const double step = 0.5 * cell_;
  const double reach = (hi_ - lo_).norm() + cell_;
  auto meets = [&](const Eigen::Vector3d& dir) {
    for (double t = step; t <= reach; t += step) {
      const Eigen::Vector3d q = p_m + dir * t;
      if (OnSurface(q)) return true;
      if ((q.array() < lo_.array() - cell_).any() || (q.array() > hi_.array() + cell_).any()) return false;
    }
    return false;
  };
  if (OnSurface(p_m)) return true;  // on the (dilated) surface: no viewpoint either
  // Try first the direction most likely to escape: away from the centroid.
  Eigen::Vector2d away = (p_m - centroid_).head<2>();
  const double base = away.norm() > 1e-9 ? std::atan2(away.y(), away.x()) : 0.0;
  for (int k = 0; k < 8; ++k) {
    const double a = base + (k % 2 ? -1 : 1) * ((k + 1) / 2) * M_PI / 4;
    if (!meets(Eigen::Vector3d(std::cos(a), std::sin(a), 0.0))) return false;
  }
  return meets(Eigen::Vector3d::UnitZ());
}

}  // namespace predrecon::planner
