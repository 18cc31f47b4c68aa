// The uncovered surface the planner must cover (Section IV-C / V of the
// paper): predicted surface points the map has not observed yet, plus
// observed surface voxels seen from fewer than two distinct viewpoints.
// Points in known free space or below the ground are dropped. Each point
// carries an outward unit normal: for map voxels from the map (oriented
// toward the cameras that saw them), for predicted points from a PCA of
// their neighbours in the prediction, oriented away from the prediction's
// interior (its centroid, or the nearest side of the internal space when one
// is given).
//
// Thread-safety: a pure function of its inputs.
#pragma once

#include <cstdint>
#include <functional>
#include <vector>

#include "absl/status/status.h"
#include "core/geometry.h"
#include "core/voxel_map.h"

namespace predrecon::planner {

struct UncoveredOptions {
  // A predicted point counts as observed when an occupied voxel lies within
  // this distance of it.
  double observed_radius_m = 0.25;
  // Neighbourhood of the PCA normals of predicted points.
  double normal_radius_m = 0.5;
  // Points below ground_height_m + ground_margin_m are ground, not target.
  double ground_height_m = 0.0;
  double ground_margin_m = 0.15;
  // A surface voxel is covered once seen from this many distinct viewpoints.
  int covered_views = 2;
  // A predicted point whose way out along its outward normal meets an
  // occupied voxel within hidden_radius_m lies behind a surface the map has
  // seen: the prediction's thickness, or an interior no camera can see. It is
  // dropped (0: keep every point).
  double hidden_radius_m = 1.2;
  // Points whose outward normal has a z component below this face the ground
  // too steeply for any capture view (under eaves and canopies): dropped.
  // -1 keeps all; LowestViewableNormalZ (core/camera.h) gives the bound for a camera.
  double min_normal_z = -1.0;
  absl::Status Validate() const;
};

struct UncoveredPoint {
  Eigen::Vector3f position_m;
  Eigen::Vector3f normal;  // outward, unit (zero when it could not be estimated)
  bool predicted = false;  // from the prediction (true) or an observed voxel seen too few times
  bool frontier = false;   // a frontier voxel (free, next to unknown), not surface
};

struct UncoveredSurface {
  std::vector<UncoveredPoint> points;
  int64_t predicted_points = 0;
  int64_t observed_points = 0;
  int64_t observed_surface_voxels = 0;  // occupied voxels of the target (above ground)
  int64_t covered_surface_voxels = 0;   // of those, seen from >= covered_views viewpoints
  int64_t hidden_points = 0;            // predicted points dropped behind the observed surface
  int64_t unviewable_points = 0;        // points dropped for facing the ground (min_normal_z)
};


// `inside` (optional) tells whether a point lies in the internal space S_I;
// normals of predicted points are then flipped to point out of it.
// The same with the map's occupied voxels already listed (map.OccupiedVoxels()),
// and optionally their observation counts (map.ObservationCount of each, in
// the same order; null: asked of the map).
UncoveredSurface ExtractUncoveredSurface(const VoxelMap& map, const std::vector<Eigen::Vector3i>& occupied,
                                         const PointCloud3f& prediction, const UncoveredOptions& options,
                                         const std::function<bool(const Eigen::Vector3d&)>& inside = {},
                                         const std::vector<uint16_t>* observation_counts = nullptr);
UncoveredSurface ExtractUncoveredSurface(const VoxelMap& map, const PointCloud3f& prediction,
                                         const UncoveredOptions& options,
                                         const std::function<bool(const Eigen::Vector3d&)>& inside = {});

// ExtractUncoveredSurface() in its two independent parts (a planner may run
// them side by side): the observed surface voxels seen from too few
// viewpoints, and the predicted points not yet observed; each part's counts
// and points. ExtractUncoveredSurface() is the first with the second
// appended by AppendUncovered() (points after points, counts summed).
UncoveredSurface ExtractObservedUncovered(const VoxelMap& map, const std::vector<Eigen::Vector3i>& occupied,
                                          const UncoveredOptions& options,
                                          const std::vector<uint16_t>* observation_counts = nullptr);
UncoveredSurface ExtractPredictedUncovered(const VoxelMap& map, const PointCloud3f& prediction,
                                           const UncoveredOptions& options,
                                           const std::function<bool(const Eigen::Vector3d&)>& inside = {});
void AppendUncovered(const UncoveredSurface& part, UncoveredSurface* into);

// Unit normals of `points` by PCA over neighbours within `radius_m` (a
// uniform-grid search), oriented away from `interior_m`. Points with fewer
// than 3 neighbours get the direction away from `interior_m`.
std::vector<Eigen::Vector3f> EstimateNormals(const std::vector<Eigen::Vector3f>& points, double radius_m,
                                             const Eigen::Vector3f& interior_m);

}  // namespace predrecon::planner
