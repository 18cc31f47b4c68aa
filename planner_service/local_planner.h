// Quality-driven local path planning (Section V-B of the paper): between the
// current pose and the next best view, a path through layers of viewpoints
// that maximises multi-view-stereo quality along the way.
//
// The clusters the local segment covers are given in travel order
// (cls_1 .. cls_NL); layer 1 is the current pose, layer NL + 1 the next best
// view, and each layer in between holds viewpoints sampled between two
// neighbouring clusters. Each pair of consecutive viewpoints and the cluster
// between them is a triangulation unit of quality
//   Q = S_vis * S_dis * S_ang                                 (Eq. 10)
//   S_vis = (r(v1, s) + r(v2, s)) / 2                         (Eq. 11; the paper's second r(v1, s) is a typo)
//   S_dis = min(dis1, dis2) / max(dis1, dis2)                 (Eq. 12)
//   S_ang = exp(-((eps - eps_d + eps1 - eps2) / kappa)^2)     (Eq. 13)
// with c_MVS = 1 / Q and the edge cost c_l = alpha1 c_MVS + (1 - alpha1) c_g
// (Eqs. 14-15). Dijkstra over the layered graph gives the path of least
// total c_l (Eq. 16).
//
// Thread-safety: pure functions over borrowed, read-only samplers.
#pragma once

#include <functional>
#include <vector>

#include "absl/status/statusor.h"
#include "core/geometry.h"
#include "core/stop_condition.h"
#include "planner_service/clustering.h"
#include "planner_service/global_tour.h"
#include "planner_service/viewpoints.h"

namespace predrecon::planner {

struct LocalPlannerOptions {
  double alpha1 = 0.8;                        // MVS vs motion
  double epsilon_d_rad = 22.5 * M_PI / 180.0; // desired triangulation angle
  double kappa = 0.2;                         // width of the angle score, radians
  double min_quality = 1e-3;                  // Q is clamped here so c_MVS stays finite
  int viewpoints_per_layer = 12;
  double view_distance_m = 5.0;               // from the clusters, along their normals
  double lateral_spread_m = 1.5;              // sampling around the ideal position
  double height_spread_m = 1.0;
  // A path through the layers longer than max_detour_share x the straight
  // distance to the goal + max_detour_m is replaced by the straight way
  // (LocalPath::detour_dropped); infinity keeps every path. The layer views
  // lie 5 m out from the clusters wherever the drone is: on village_house a
  // local path of 11.6 m (47 s) led to a view 4.3 m away, behind and below
  // the drone; the drone flew 8 s of it, replanned, and the next plan put the
  // same views in front of it again, for 8 plans.
  double max_detour_share = 1.3;
  double max_detour_m = 1.5;
  GlobalTourOptions motion;                   // v_max and omega of c_g
  absl::Status Validate() const;
};

// One triangulation unit's quality and its factors.
struct TriangulationQuality {
  double s_vis = 0, s_dis = 0, s_ang = 0;
  double q() const { return s_vis * s_dis * s_ang; }
};

// Q of two viewpoints over a cluster (centroid `centroid_m`, outward normal
// `normal`) with visibility ratios r1, r2.
TriangulationQuality Quality(const Pose4& v1, const Pose4& v2, double r1, double r2, const Eigen::Vector3d& centroid_m,
                             const Eigen::Vector3d& normal, const LocalPlannerOptions& options);

// The layered graph in the abstract: layers of candidate poses, and the
// edge cost between a node of layer k and one of layer k + 1 (infinite = no
// edge). Dijkstra from the single node of layer 0 to the single node of the
// last layer; returns the chosen node index per layer.
absl::StatusOr<std::vector<int>> ShortestLayeredPath(
    const std::vector<int>& layer_sizes, const std::function<double(int layer, int from, int to)>& edge_cost,
    const StopCondition& stop = {});

struct LocalPath {
  std::vector<Pose4> poses;             // current pose ... next best view
  std::vector<double> unit_quality;     // Q of each triangulation unit
  double cost = 0.0;                    // sum of c_l
  // The layers' path made too long a detour: `poses` is {start, goal}.
  bool detour_dropped = false;
};

// Plans the local path from `start` to `goal` over `clusters` (in travel
// order; each with its points). With no clusters the path is start -> goal.
absl::StatusOr<LocalPath> PlanLocalPath(const Pose4& start, const Pose4& goal,
                                        const std::vector<SurfaceClusterInfo>& clusters,
                                        const std::vector<std::vector<Eigen::Vector3f>>& cluster_points,
                                        const ViewpointSampler& sampler, const PathFinder& paths,
                                        const LocalPlannerOptions& options, const StopCondition& stop = {});

}  // namespace predrecon::planner
