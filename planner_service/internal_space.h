// The internal space S_I of the predicted surface M_P (Section IV-B of the
// paper): where no viewpoint may be and through which no camera sees.
//
// The paper estimates S_I with GHPR (Katz and Tal); this build uses an
// enclosure test on M_P instead: M_P is rasterised into cells of `cell_m`
// (dilated by one cell to close the gaps between samples), and a point is
// internal when rays in eight horizontal directions and straight up all
// meet the surface within the surface's extent. A courtyard (open on one
// side or above) is not internal; the inside of a building is. GHPR itself
// has not landed yet.
//
// Thread-safety: immutable after construction.
#pragma once

#include <cstdint>
#include <vector>

#include <Eigen/Core>

#include "absl/container/flat_hash_set.h"

namespace predrecon::planner {

class InternalSpace {
 public:
  InternalSpace() = default;  // empty: contains nothing, blocks nothing
  InternalSpace(const std::vector<Eigen::Vector3f>& surface_m, double cell_m = 0.4);

  bool empty() const { return cells_.empty(); }
  // Whether `p` is enclosed by the surface (S_I) or on it (within a cell).
  bool Contains(const Eigen::Vector3d& p_m) const;
  // Whether `p` lies on the (dilated) surface: sight lines stop there.
  bool OnSurface(const Eigen::Vector3d& p_m) const;
  double cell_m() const { return cell_; }

 private:
  Eigen::Vector3i Cell(const Eigen::Vector3d& p) const { return (p / cell_).array().floor().cast<int>(); }
  static int64_t Key(const Eigen::Vector3i& c) {
    return (int64_t{c.x() & 0x1fffff} << 42) | (int64_t{c.y() & 0x1fffff} << 21) | int64_t{c.z() & 0x1fffff};
  }
  double cell_ = 0.4;
  absl::flat_hash_set<int64_t> cells_;
  Eigen::Vector3d lo_ = Eigen::Vector3d::Zero(), hi_ = Eigen::Vector3d::Zero();
  Eigen::Vector3d centroid_ = Eigen::Vector3d::Zero();
};

}  // namespace predrecon::planner
