#include "planner_service/hierarchical_planner.h"

#include <atomic>
#include <chrono>
#include <cmath>

#include "absl/container/flat_hash_set.h"
#include "absl/strings/str_cat.h"
#include "core/camera.h"
#include "core/esdf.h"
#include "core/proto_convert.h"
#include "core/voxel_map.h"
#include "planner_service/astar.h"
#include "planner_service/clustering.h"
#include "planner_service/drone_cache.h"
#include "planner_service/global_tour.h"
#include "planner_service/internal/parallel_for.h"
#include "planner_service/internal_space.h"
#include "planner_service/local_planner.h"
#include "planner_service/trajectory/optimizer.h"
#include "planner_service/uncovered.h"
#include "planner_service/viewpoints.h"

namespace predrecon::planner {
namespace {

using Clock = std::chrono::steady_clock;

// Share of the safety margin a trajectory must keep to be accepted.
constexpr double kValidationShareOfMargin = 0.6;

double Ms(Clock::time_point a, Clock::time_point b) { return std::chrono::duration<double, std::milli>(b - a).count(); }

// Frontier voxels (free, next to unknown) as "surface" to explore, with the
// normal pointing into the unknown; one per 4^3-voxel cell, so the frontier
// of a whole frustum stays a few thousand points.
std::vector<UncoveredPoint> Frontier(const VoxelMap& map, double ground_m) {
  std::vector<UncoveredPoint> out;
  absl::flat_hash_set<int64_t> taken;
  for (const Eigen::Vector3i& v : map.VoxelsInState(VoxelState::kFree)) {
    Eigen::Vector3f into_unknown = Eigen::Vector3f::Zero();
    for (int a = 0; a < 3; ++a)
      for (int s : {-1, 1}) {
        const Eigen::Vector3i u = v + Eigen::Vector3i::Unit(a) * s;
        if (map.InMap(u) && map.State(u) == VoxelState::kUnknown) into_unknown += Eigen::Vector3f::Unit(a) * s;
      }
    if (into_unknown.squaredNorm() == 0) continue;
    const Eigen::Vector3f p = map.VoxelCenter(v).cast<float>();
    if (p.z() < ground_m + 0.3) continue;
    const Eigen::Vector3i cell = v.array() / 4;
    if (!taken.insert(map.LinearIndex(cell)).second) continue;
    out.push_back({p, into_unknown.normalized(), false});
  }
  return out;
}

// The points of `cloud` (and their normals) inside the map's grid. The map
// is the whole world the planner knows: a predicted point outside it could
// never be seen as covered, and a far-away one would stretch every grid sized
// by the prediction's extent (a single point at x = -4.6e11 m crashed the
// server; validation now also bounds coordinates by kWorldLimit_m).
PointCloud3f WithinMap(const PointCloud3f& cloud, const VoxelMap& map, int64_t* dropped) {
  const Eigen::Vector3f lo = map.origin().cast<float>();
  const Eigen::Vector3f hi = (map.origin() + map.dims_vox().cast<double>() * map.resolution()).cast<float>();
  PointCloud3f out;
  out.points_m.reserve(cloud.size());
  if (cloud.has_normals()) out.normals.reserve(cloud.size());
  for (std::size_t i = 0; i < cloud.size(); ++i) {
    const Eigen::Vector3f& p = cloud.points_m[i];
    if ((p.array() < lo.array()).any() || (p.array() >= hi.array()).any()) continue;
    out.points_m.push_back(p);
    if (cloud.has_normals()) out.normals.push_back(cloud.normals[i]);
  }
  *dropped = static_cast<int64_t>(cloud.size() - out.size());
  return out;
}

// Splits a cluster into `parts` sub-clusters along its principal direction
// (the local planner's cls_1 .. cls_NL), in the order seen from `from`.
std::vector<SurfaceClusterInfo> Subdivide(const SurfaceClusterInfo& cluster, const std::vector<UncoveredPoint>& points,
                                          int parts, const Eigen::Vector3f& from) {
  Eigen::Vector3f axis = cluster.normal.cross(Eigen::Vector3f::UnitZ());
  if (axis.squaredNorm() < 1e-6f) axis = Eigen::Vector3f::UnitX();
  axis.normalize();
  if (axis.dot(cluster.centroid_m - from) < 0) axis = -axis;
  float lo = 1e30f, hi = -1e30f;
  for (uint32_t i : cluster.members) {
    const float t = axis.dot(points[i].position_m - cluster.centroid_m);
    lo = std::min(lo, t);
    hi = std::max(hi, t);
  }
  std::vector<SurfaceClusterInfo> subs(parts);
  for (uint32_t i : cluster.members) {
    const float t = axis.dot(points[i].position_m - cluster.centroid_m);
    const int k = std::min(parts - 1, static_cast<int>((t - lo) / std::max(1e-6f, hi - lo) * parts));
    subs[k].members.push_back(i);
  }
  std::vector<SurfaceClusterInfo> out;
  for (SurfaceClusterInfo& s : subs) {
    if (s.members.empty()) continue;
    Eigen::Vector3f sum = Eigen::Vector3f::Zero();
    for (uint32_t i : s.members) sum += points[i].position_m;
    s.centroid_m = sum / static_cast<float>(s.members.size());
    s.normal = cluster.normal;
    out.push_back(std::move(s));
  }
  return out;
}

class HierarchicalPlanner final : public Planner {
 public:
  explicit HierarchicalPlanner(const HierarchicalPlannerOptions& options) : threads_(std::max(1, options.threads)) {
    if (options.cache_drones > 0) cache_ = std::make_unique<DroneCache>(options.cache_drones);
  }

  absl::StatusOr<v1::PlanResponse> Plan(const PlanInput& in, const StopCondition& stop) override {
    // The drone's cached map, ESDF and S_I (drone_cache.h), back into the
    // cache however the plan ends.
    const bool use_cache = cache_ != nullptr && !in.drone_id.empty();
    std::unique_ptr<DroneMapState> state = use_cache ? cache_->Take(in.drone_id) : nullptr;
    if (state == nullptr) state = std::make_unique<DroneMapState>();
    struct Return {
      DroneCache* cache;
      const std::string& drone;
      std::unique_ptr<DroneMapState>& state;
      ~Return() {
        if (cache != nullptr) cache->Put(drone, std::move(state));
      }
    } give_back{use_cache ? cache_.get() : nullptr, in.drone_id, state};
    return PlanWith(in, stop, state.get());
  }

 private:
  absl::StatusOr<v1::PlanResponse> PlanWith(const PlanInput& in, const StopCondition& stop, DroneMapState* state) {
    v1::PlanResponse response;
    auto* timings = response.mutable_timings();
    const v1::PlannerParams& p = in.params;
    const v1::MissionConfig& config = in.config;

    // The map and its distance field: built, or brought up to date.
    auto t = Clock::now();
    EsdfOptions esdf_options;
    esdf_options.max_distance_m = std::max(1.0, config.safety_margin_m() + 0.5);
    if (absl::Status s = state->Sync(in.map, in.map_crc32, esdf_options); !s.ok()) return s;
    const VoxelMap* map = &state->map();
    const Esdf* esdf = &state->esdf();
    timings->set_decode_ms(in.decode_ms + Ms(t, Clock::now()));
    if (absl::Status s = stop.Check("planning"); !s.ok()) return s;

    // What is left to cover: M_P within the map, and the map's own surface.
    t = Clock::now();
    int64_t outside_map = 0;
    const PointCloud3f predicted = WithinMap(in.predicted_surface, *map, &outside_map);
    const bool explore = in.mode == v1::PLAN_MODE_EXPLORATION ||
                         (in.mode == v1::PLAN_MODE_UNSPECIFIED && in.predicted_surface.empty());
    UncoveredOptions uncovered_options;
    uncovered_options.ground_height_m = config.ground_height_m();
    // Surfaces the capture camera sees only at grazing angles (> 60 deg off
    // their normal) are not asked for: no viewpoint could cover them.
    uncovered_options.min_normal_z = LowestViewableNormalZ(config.capture_camera().pitch_rad(),
                                                       config.capture_camera().vfov_rad(), kMaxViewIncidence_rad);
    UncoveredSurface uncovered = ExtractUncoveredSurface(*map, explore ? PointCloud3f() : predicted,
                                                         uncovered_options);
    if (explore) {
      std::vector<UncoveredPoint> frontier = Frontier(*map, config.ground_height_m());
      uncovered.points.insert(uncovered.points.end(), frontier.begin(), frontier.end());
    }
    timings->set_uncovered_ms(Ms(t, Clock::now()));
    auto* summary = response.mutable_uncovered();
    summary->set_predicted_points(uncovered.predicted_points);
    summary->set_observed_points(uncovered.observed_points);
    summary->set_total_points(uncovered.points.size());
    summary->set_observed_surface_voxels(uncovered.observed_surface_voxels);
    summary->set_covered_surface_voxels(uncovered.covered_surface_voxels);
    // The internal space S_I of M_P (GHPR from views around it; internal_space.h).
    // M_P already holds the observed points SPM was given.
    t = Clock::now();
    static const InternalSpace kNoInternalSpace;
    const InternalSpace* internal_space = &kNoInternalSpace;
    std::string internal_note;
    const bool use_internal = !p.has_enable_ghpr() || p.enable_ghpr();
    if (use_internal && !explore && !predicted.empty()) {
      InternalSpaceOptions internal_options;
      internal_options.clearance_m = config.safety_margin_m();
      internal_space = state->FindInternalSpace(predicted.points_m, internal_options);
      if (internal_space == nullptr) {
        auto built = InternalSpace::Build(predicted.points_m, internal_options);
        if (built.ok()) {
          state->SetInternalSpace(predicted.points_m, internal_options, *std::move(built));
          internal_space = state->FindInternalSpace(predicted.points_m, internal_options);
        } else {
          internal_space = &kNoInternalSpace;
          internal_note = absl::StrCat("; no internal space: ", built.status().message());
        }
      }
    }
    const InternalSpace& internal = *internal_space;
    timings->set_ghpr_ms(Ms(t, Clock::now()));

    t = Clock::now();
    ClusteringOptions cluster_options;
    if (p.has_cluster_size_m()) cluster_options.max_extent_m = p.cluster_size_m();
    if (p.has_cluster_normal_angle_rad()) cluster_options.normal_angle_rad = p.cluster_normal_angle_rad();
    if (explore) {
      // Frontier points are sparse (one per 0.4 m cell): neighbours lie further apart.
      cluster_options.neighbour_radius_m = 0.8;
      cluster_options.min_points = 4;
      cluster_options.max_clusters = 60;
    }
    if (p.has_max_global_clusters()) cluster_options.max_clusters = static_cast<int>(p.max_global_clusters());
    const std::vector<SurfaceClusterInfo> clusters = ClusterSurface(uncovered.points, cluster_options);
    timings->set_clustering_ms(Ms(t, Clock::now()));
    if (clusters.empty()) {
      response.set_status(v1::PLAN_STATUS_COMPLETE);
      response.set_complete(true);
      response.set_message(explore ? "nothing left to explore" : "no uncovered surface left");
      return response;
    }

    // The best viewpoint of every cluster.
    t = Clock::now();
    ViewpointOptions vp;
    if (p.has_view_radius_min_m()) vp.radius_min_m = p.view_radius_min_m();
    if (p.has_view_radius_max_m()) vp.radius_max_m = p.view_radius_max_m();
    if (p.has_view_fan_angle_rad()) vp.fan_half_angle_rad = p.view_fan_angle_rad();
    if (p.has_view_height_range_m()) {
      vp.height_min_m = -p.view_height_range_m();
      vp.height_max_m = p.view_height_range_m();
    }
    vp.clearance_m = config.safety_margin_m();
    vp.min_height_m = config.ground_height_m() + config.min_height_m();
    if (config.has_flight_bounds()) vp.flight_bounds_m = FromProto(config.flight_bounds());
    const PinholeCamera camera = PinholeCamera::FromProto(config.capture_camera());
    std::function<bool(const Eigen::Vector3d&)> inside, occluder;
    if (!internal.empty()) {
      // No viewpoint in S_I or within the safety margin of it.
      inside = [&internal](const Eigen::Vector3d& q) { return internal.WithinClearance(q); };
      // Sight lines stop at S_I (its shell is the surface M_P shows).
      occluder = [&internal](const Eigen::Vector3d& q) { return internal.Contains(q); };
      // The surface is a cell or two thick on the grid: a sight line may end inside it.
      vp.occlusion_tolerance_m = std::max(vp.occlusion_tolerance_m, 2.5 * internal.cell_m());
    }
    const ViewpointSampler sampler(map, esdf, camera, config.capture_camera().pitch_rad(), vp, inside,
                                   occluder);
    std::vector<Pose4> viewpoints;
    std::vector<int> viewpoint_cluster;
    std::vector<std::vector<Eigen::Vector3f>> cluster_points(clusters.size());
    for (std::size_t c = 0; c < clusters.size(); ++c)
      for (uint32_t i : clusters[c].members) cluster_points[c].push_back(uncovered.points[i].position_m);
    // Every cluster's best viewpoint, on `threads_` threads: each writes its
    // own slot, so the plan is the same whatever the thread count.
    std::vector<ScoredViewpoint> best(clusters.size());
    std::vector<char> found(clusters.size(), 0);
    std::atomic<bool> stopped{false};
    internal::ParallelFor(static_cast<int>(clusters.size()), threads_, [&](int c) {
      if (stopped.load(std::memory_order_relaxed)) return;
      found[c] = sampler.Best(clusters[c], cluster_points[c], &best[c]);
      if (stop.ShouldStop()) stopped = true;
    });
    if (absl::Status s = stop.Check("viewpoint sampling"); !s.ok()) return s;
    for (std::size_t c = 0; c < clusters.size(); ++c) {
      auto* cluster = response.add_clusters();
      cluster->set_id(c);
      ToProto(clusters[c].centroid_m.cast<double>(), cluster->mutable_centroid_m());
      ToProto(clusters[c].normal.cast<double>(), cluster->mutable_normal());
      cluster->set_points(clusters[c].members.size());
      if (!found[c] || best[c].visibility_ratio <= 0) continue;
      viewpoints.push_back(best[c].pose);
      viewpoint_cluster.push_back(static_cast<int>(c));
      auto* v = response.add_global_viewpoints();
      *v->mutable_pose() = ToProto(best[c].pose);
      v->set_cluster_id(c);
      v->set_visibility_ratio(best[c].visibility_ratio);
    }
    timings->set_viewpoints_ms(Ms(t, Clock::now()));
    if (viewpoints.empty()) {
      response.set_status(v1::PLAN_STATUS_NO_PATH);
      response.set_message(absl::StrCat(clusters.size(), " clusters left, none with an admissible viewpoint"));
      return response;
    }

    // The global tour.
    PathOptions path_options;
    path_options.clearance_m = config.safety_margin_m();
    path_options.unknown_is_free = true;  // the prediction says where the building is; unknown space is flyable
    if (p.has_astar_time_budget_ms()) path_options.time_budget_ms = p.astar_time_budget_ms();
    const PathFinder paths(map, esdf, path_options);
    GlobalTourOptions tour_options;
    if (p.has_beta1()) tour_options.beta1 = p.beta1();
    if (p.has_beta2()) tour_options.beta2 = p.beta2();
    if (p.has_enable_consistency_cost()) tour_options.consistency_cost = p.enable_consistency_cost();
    tour_options.v_max_mps = config.limits().max_velocity_mps();
    tour_options.yaw_rate_radps = config.limits().max_yaw_rate_radps();
    tour_options.threads = threads_;
    if (p.has_atsp_time_budget_ms()) tour_options.atsp.time_budget = absl::Milliseconds(p.atsp_time_budget_ms());
    auto tour = PlanGlobalTour(in.pose, in.last_global_direction, viewpoints, paths, tour_options, stop);
    if (!tour.ok()) return tour.status();
    timings->set_cost_matrix_ms(tour->cost_matrix_ms);
    timings->set_atsp_ms(tour->atsp_ms);
    for (int i : tour->order) response.add_global_tour(i);
    const int nbv = tour->order.front();
    const Pose4& next = viewpoints[nbv];
    ToProto((next.position_m - in.pose.position_m).normalized(), response.mutable_global_direction());

    // The local path to the next best view.
    t = Clock::now();
    LocalPlannerOptions local_options;
    if (p.has_alpha1()) local_options.alpha1 = p.alpha1();
    if (p.has_epsilon_d_rad()) local_options.epsilon_d_rad = p.epsilon_d_rad();
    if (p.has_kappa()) local_options.kappa = p.kappa();
    local_options.motion = tour_options;
    const bool local_mvs = !p.has_enable_local_mvs() || p.enable_local_mvs();
    std::vector<Pose4> local = {in.pose, next};
    if (local_mvs) {
      const SurfaceClusterInfo& target = clusters[viewpoint_cluster[nbv]];
      const std::vector<SurfaceClusterInfo> subs = Subdivide(target, uncovered.points, 3, in.pose.position_m.cast<float>());
      std::vector<std::vector<Eigen::Vector3f>> sub_points(subs.size());
      for (std::size_t k = 0; k < subs.size(); ++k)
        for (uint32_t i : subs[k].members) sub_points[k].push_back(uncovered.points[i].position_m);
      auto path = PlanLocalPath(in.pose, next, subs, sub_points, sampler, paths, local_options, stop);
      if (path.ok()) {
        local = path->poses;
      } else if (path.status().code() == absl::StatusCode::kDeadlineExceeded ||
                 path.status().code() == absl::StatusCode::kCancelled) {
        return path.status();
      }
    }
    if (local.size() == 2 && !paths.SegmentFree(in.pose.position_m, next.position_m)) {
      // No free straight line to the next best view: go by A*'s waypoints,
      // turning toward the view's yaw along the way.
      const PathResult route = paths.FindPath(in.pose.position_m, next.position_m, stop);
      if (route.found() && route.waypoints_m.size() > 2) {
        local.clear();
        const double total_yaw = NormalizeAngle(next.yaw_rad - in.pose.yaw_rad);
        double along = 0.0;
        for (std::size_t w = 0; w < route.waypoints_m.size(); ++w) {
          if (w > 0) along += (route.waypoints_m[w] - route.waypoints_m[w - 1]).norm();
          Pose4 pose;
          pose.position_m = route.waypoints_m[w];
          pose.yaw_rad = NormalizeAngle(in.pose.yaw_rad + total_yaw * along / std::max(route.length_m, 1e-9));
          local.push_back(pose);
        }
      }
    }
    for (const Pose4& pose : local) {
      auto* v = response.add_local_path();
      *v->mutable_pose() = ToProto(pose);
    }
    timings->set_local_ms(Ms(t, Clock::now()));

    // The trajectory: a minimum-time B-spline through the local path, checked
    // against the map and the limits.
    t = Clock::now();
    TrajectoryProblem problem;
    problem.waypoints = local;
    problem.start.velocity_mps = in.velocity_mps;
    problem.start.acceleration_mps2 = in.acceleration_mps2;
    problem.map = map;
    problem.esdf = esdf;
    problem.limits.max_velocity_mps = config.limits().max_velocity_mps();
    problem.limits.max_acceleration_mps2 = config.limits().max_acceleration_mps2();
    problem.limits.max_yaw_rate_radps = config.limits().max_yaw_rate_radps();
    problem.clearance_m = std::min(config.safety_margin_m(), esdf_options.max_distance_m);
    problem.desired_clearance_m = std::min(std::max(problem.clearance_m, 0.8), esdf_options.max_distance_m);
    // Rejected only below 60 % of the margin (0.3 m of 0.5): the viewpoints
    // and A* paths keep the full margin, but the smooth curve through them
    // came 0.40-0.45 m from a wall in narrow places, and the same NO_PATH
    // then repeated until the mission gave up (3 of 10 benchmark runs).
    problem.validation_clearance_m = kValidationShareOfMargin * problem.clearance_m;
    problem.unknown_is_free = true;
    auto trajectory = OptimizeTrajectory(problem, TrajectoryOptions(), stop);
    timings->set_trajectory_ms(Ms(t, Clock::now()));
    std::string trajectory_error;
    if (!trajectory.ok()) {
      // Out of time or cancelled: say so. Anything else (e.g. a diverged
      // optimisation) is this plan's failure, not the request's: no path now.
      if (absl::IsDeadlineExceeded(trajectory.status()) || absl::IsCancelled(trajectory.status())) {
        return trajectory.status();
      }
      trajectory_error = absl::StrCat("; trajectory optimisation failed: ", trajectory.status().message());
      TrajectoryResult failed;
      failed.summary.status = TrajectoryStatus::kFailed;
      trajectory = std::move(failed);
    }
    const TrajectorySummary& ts = trajectory->summary;
    if (ts.status != TrajectoryStatus::kFailed) {
      auto* out = response.mutable_trajectory();
      const SplineTrajectory& spline = trajectory->trajectory;
      out->set_start_time_s(in.time_s);
      out->set_duration_s(spline.duration_s());
      out->set_degree(spline.position.degree());
      out->set_knot_span_s(spline.knot_span_s());
      const Eigen::MatrixXd& cp = spline.position.control_points();
      for (int i = 0; i < cp.cols(); ++i)
        for (int a = 0; a < 3; ++a) out->add_control_points_m(cp(a, i));
      out->set_yaw_degree(spline.yaw.degree());
      const Eigen::MatrixXd& yp = spline.yaw.control_points();
      for (int i = 0; i < yp.cols(); ++i) out->add_yaw_control_points_rad(yp(0, i));
      const SampledTrajectory& samples = trajectory->samples;
      out->set_sample_period_s(samples.period_s);
      for (std::size_t k = 0; k < samples.positions_m.size(); ++k) {
        for (int a = 0; a < 3; ++a) {
          out->add_sample_positions_m(samples.positions_m[k][a]);
          out->add_sample_velocities_mps(samples.velocities_mps[k][a]);
        }
        out->add_sample_yaws_rad(samples.yaws_rad[k]);
      }
    }
    const std::string what = absl::StrCat(explore ? "exploring: " : "", uncovered.points.size(),
                                          " uncovered points in ", clusters.size(), " clusters (", uncovered.hidden_points,
                                          " predicted points hidden behind the map's surface and ",
                                          uncovered.unviewable_points, " facing the ground left out",
                                          outside_map > 0 ? absl::StrCat(", ", outside_map, " outside the map ignored") : "",
                                          "), ", viewpoints.size(),
                                          " viewpoints; trajectory ", TrajectoryStatusName(ts.status), " (",
                                          ts.duration_s, " s)", trajectory_error);
    switch (ts.status) {
      case TrajectoryStatus::kOk:
        response.set_status(v1::PLAN_STATUS_OK);
        break;
      case TrajectoryStatus::kInfeasible:
        response.set_status(v1::PLAN_STATUS_APPROXIMATE);
        response.set_approximate(true);
        break;
      case TrajectoryStatus::kCollision:
      case TrajectoryStatus::kFailed:
        response.set_status(v1::PLAN_STATUS_NO_PATH);
        break;
    }
    if (ts.cut_short) response.set_approximate(true);
    response.set_message(absl::StrCat(ts.message.empty() ? what : absl::StrCat(what, ": ", ts.message), internal_note));
    return response;
  }

  const int threads_;
  std::unique_ptr<DroneCache> cache_;  // null: every request from scratch
};

}  // namespace

std::unique_ptr<Planner> MakeHierarchicalPlanner(const HierarchicalPlannerOptions& options) {
  return std::make_unique<HierarchicalPlanner>(options);
}
std::unique_ptr<Planner> MakeHierarchicalPlanner() { return MakeHierarchicalPlanner(HierarchicalPlannerOptions()); }

}  // namespace predrecon::planner
