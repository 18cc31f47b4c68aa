// The internal space S_I of the predicted surface M_P (Section IV-B of the
// paper): where no viewpoint may be and through which no camera sees.
//
// The paper obtains S_I by applying GHPR (Katz and Tal 2015, ghpr.h) to M_P.
// GHPR answers "what does one viewpoint see"; S_I needs the space that no
// outside viewpoint can reach. We build it like this:
//
//  1. M_P is down-sampled to at most `max_points` points (one per voxel of a
//     size chosen to fit), which keeps the convex hulls cheap.
//  2. GHPR runs from virtual viewpoints around the surface: `ring_views`
//     on a horizontal circle through the centre of the surface's bounding
//     box, `view_distance` bounding radii out, and one straight above.
//     Each gives the visible points and, from its hull, a closed
//     triangulation of the surface that viewpoint sees. The union of the
//     visible points is the outer surface; points hidden from every view
//     (interior clutter of a prediction, inner faces) are dropped.
//  3. Each view's visible surface is rasterised into a depth image
//     (`image_px` square, framing the bounding sphere).
//  4. A cell of the `cell_m` grid over the bounding box is internal when its
//     centre lies behind the visible surface (or within half a cell in front
//     of it) in every view's depth image: no viewpoint outside sees it. The
//     inside of a closed building is internal; a courtyard or a U's open yard
//     is seen from above or from its open side and is not. (The test runs on
//     a lattice of twice the cell first; only cells where the lattice
//     disagrees are tested one by one.)
//
// Contains() is then one lookup: S_I, plus the cells of the visible points.
// OnSurface() is the shell of S_I (cells of S_I next to free cells) and the
// cells of the visible points: where sight lines toward the surface end.
// WithinClearance() adds the cells within `clearance_m` (the safety margin)
// of S_I: where no viewpoint may be.
//
// Differences to the paper's public implementation (which computes GHPR but
// leaves its call commented out): there, one GHPR with gamma = 0.0005; here
// several views, a stronger default gamma (see GhprOptions), and the
// visible surfaces turned into a volume on a grid.
//
// Thread-safety: immutable after construction.
#pragma once

#include <cstdint>
#include <vector>

#include <Eigen/Core>

#include "absl/status/status.h"
#include "absl/status/statusor.h"
#include "planner_service/ghpr.h"

namespace predrecon::planner {

struct InternalSpaceOptions {
  double cell_m = 0.4;     // grid of Contains() / OnSurface(), metres
  int max_points = 1500;   // M_P is down-sampled to at most this many points before GHPR
  int ring_views = 8;      // virtual GHPR viewpoints on the horizontal circle (the first at +x)
  bool view_from_above = true;
  double view_distance = 2.0;  // viewpoints' distance from the centre, in bounding radii (> 1)
  int image_px = 128;          // side of each view's depth image, pixels
  // WithinClearance() answers true up to this far from S_I (the planner's
  // safety margin), metres.
  double clearance_m = 0.5;
  GhprOptions ghpr;
  // OK, or kInvalidArgument naming the violated constraint.
  absl::Status Validate() const;
};

struct InternalSpaceStats {
  int input_points = 0;
  int sampled_points = 0;   // after down-sampling
  int visible_points = 0;   // visible from at least one view: the outer surface
  int views = 0;
  double sample_voxel_m = 0.0;  // down-sampling voxel size
  int internal_cells = 0;
  int tested_cells = 0;  // cells tested one by one (near the boundary of S_I)
  double sample_ms = 0.0, ghpr_ms = 0.0, raster_ms = 0.0, grid_ms = 0.0;
};

class InternalSpace {
 public:
  InternalSpace() = default;  // empty: contains nothing, blocks nothing
  // S_I of `surface_m` (world frame, metres) with default options but `cell_m`;
  // empty when Build fails.
  explicit InternalSpace(const std::vector<Eigen::Vector3f>& surface_m, double cell_m = 0.4);
  // Errors: kInvalidArgument for bad options; those of Ghpr(). Fewer than
  // 4 points give an empty space.
  static absl::StatusOr<InternalSpace> Build(const std::vector<Eigen::Vector3f>& surface_m,
                                             const InternalSpaceOptions& options = InternalSpaceOptions());

  bool empty() const { return flags_.empty(); }
  // Whether `p` is in S_I or in a cell of the outer surface: no viewpoint there.
  bool Contains(const Eigen::Vector3d& p_m) const { return Flags(p_m) & kContains; }
  // Whether `p` lies on the surface (S_I's shell or a visible point's cell): sight lines stop there.
  bool OnSurface(const Eigen::Vector3d& p_m) const { return Flags(p_m) & kSurface; }
  // Whether `p` is in S_I or within clearance_m of it: no viewpoint there.
  // Conservative by up to a cell: true for every point of a cell whose box
  // comes within clearance_m of a cell of S_I.
  bool WithinClearance(const Eigen::Vector3d& p_m) const { return Flags(p_m) & kNear; }
  double clearance_m() const { return clearance_; }
  double cell_m() const { return cell_; }
  // The GHPR-visible points of the down-sampled surface: the outer surface M_P shows.
  const std::vector<Eigen::Vector3f>& visible_surface() const { return visible_; }
  const InternalSpaceStats& stats() const { return stats_; }

 private:
  static constexpr uint8_t kContains = 1, kSurface = 2, kNear = 4;
  uint8_t Flags(const Eigen::Vector3d& p) const {
    if (flags_.empty()) return 0;
    const Eigen::Vector3d g = (p - origin_) / cell_;
    if (!(g.x() >= 0 && g.y() >= 0 && g.z() >= 0)) return 0;
    const int x = static_cast<int>(g.x()), y = static_cast<int>(g.y()), z = static_cast<int>(g.z());
    if (x >= size_.x() || y >= size_.y() || z >= size_.z()) return 0;
    return flags_[(static_cast<int64_t>(z) * size_.y() + y) * size_.x() + x];
  }

  double cell_ = 0.4;
  double clearance_ = 0.0;
  Eigen::Vector3d origin_ = Eigen::Vector3d::Zero();  // corner of cell (0, 0, 0)
  Eigen::Vector3i size_ = Eigen::Vector3i::Zero();
  std::vector<uint8_t> flags_;  // x fastest
  std::vector<Eigen::Vector3f> visible_;
  InternalSpaceStats stats_;
};

}  // namespace predrecon::planner
