#include "planner_service/viewpoints.h"

#include <algorithm>
#include <cmath>
#include <limits>

namespace predrecon::planner {

absl::Status ViewpointOptions::Validate() const {
  if (!(radius_min_m > 0 && radius_max_m >= radius_min_m)) {
    return absl::InvalidArgumentError("radius_min_m, radius_max_m: need 0 < min <= max");
  }
  if (!(fan_half_angle_rad >= 0 && fan_half_angle_rad <= M_PI)) {
    return absl::InvalidArgumentError("fan_half_angle_rad: must be in [0, pi]");
  }
  if (!(height_max_m >= height_min_m)) return absl::InvalidArgumentError("height_max_m: must be >= height_min_m");
  if (radius_samples < 1 || angle_samples < 1 || height_samples < 1) {
    return absl::InvalidArgumentError("radius_samples, angle_samples, height_samples: must be >= 1");
  }
  if (!(clearance_m >= 0) || !(occlusion_tolerance_m >= 0)) {
    return absl::InvalidArgumentError("clearance_m, occlusion_tolerance_m: must be >= 0");
  }
  if (!(avoid_radius_m >= 0) || !(avoid_yaw_rad >= 0)) {
    return absl::InvalidArgumentError("avoid_radius_m, avoid_yaw_rad: must be >= 0");
  }
  if (!(relaxed_radius_min_m > 0) || !(relaxed_fan_half_angle_rad >= 0 && relaxed_fan_half_angle_rad <= M_PI)) {
    return absl::InvalidArgumentError("relaxed_radius_min_m: must be > 0; relaxed_fan_half_angle_rad: in [0, pi]");
  }
  return absl::OkStatus();
}

ViewpointSampler::ViewpointSampler(const VoxelMap* map, const Esdf* esdf, PinholeCamera camera, double pitch_rad,
                                   ViewpointOptions options, std::function<bool(const Eigen::Vector3d&)> internal,
                                   std::function<bool(const Eigen::Vector3d&)> occluder)
    : map_(map),
      esdf_(esdf),
      camera_(camera),
      pitch_rad_(pitch_rad),
      options_(options),
      internal_(std::move(internal)),
      occluder_(std::move(occluder)) {}

bool ViewpointSampler::Admissible(const Eigen::Vector3d& p) const {
  if (!options_.flight_bounds_m.contains(p) || p.z() < options_.min_height_m) return false;
  if (!map_->InMap(p) || map_->State(p) == VoxelState::kOccupied) return false;
  if (esdf_->VoxelDistance(map_->VoxelIndex(p)) < options_.clearance_m) return false;
  return !(internal_ && internal_(p));
}

bool SameView(const Pose4& v, const Pose4& taken, double radius_m, double yaw_rad) {
  return (v.position_m - taken.position_m).norm() < radius_m && YawDistance(v.yaw_rad, taken.yaw_rad) < yaw_rad;
}

bool ViewpointSampler::Taken(const Pose4& v) const {
  if (options_.avoid_radius_m <= 0) return false;
  for (const Pose4& a : options_.avoid_poses) {
    if (SameView(v, a, options_.avoid_radius_m, options_.avoid_yaw_rad)) return true;
  }
  return false;
}

bool ViewpointSampler::LineOfSight(const Eigen::Vector3d& from, const Eigen::Vector3d& to) const {
  const Eigen::Vector3d d = to - from;
  const double len = d.norm();
  const double stop = len - options_.occlusion_tolerance_m;
  const double step = 0.5 * map_->resolution();
  // Samples every half voxel; the map and the occluder are asked once per
  // voxel the samples enter.
  Eigen::Vector3i last(std::numeric_limits<int>::min(), 0, 0);
  VoxelMap::StateReader state(*map_);
  for (double t = step; t < stop; t += step) {
    const Eigen::Vector3d p = from + d * (t / len);
    const Eigen::Vector3i v = map_->VoxelIndex(p);
    if (v == last) continue;
    last = v;
    if (state(v) == VoxelState::kOccupied) return false;
    if (occluder_ && occluder_(p)) return false;
  }
  return true;
}

bool ViewpointSampler::InView(const Eigen::Isometry3d& T_C_W, const Eigen::Vector3f& point) const {
  const Eigen::Vector3d p_C = T_C_W * point.cast<double>();
  Eigen::Vector2d uv;
  if (!camera_.Project(p_C, &uv)) return false;  // outside the frustum (the reference counted these as visible)
  const double range = p_C.norm();
  return range >= camera_.min_range_m && range <= camera_.max_range_m;
}

bool ViewpointSampler::Visible(const Pose4& v, const Eigen::Isometry3d& T_C_W, const Eigen::Vector3f& point) const {
  return InView(T_C_W, point) && LineOfSight(v.position_m, point.cast<double>());
}

double ViewpointSampler::VisibilityRatio(const Pose4& v, const std::vector<Eigen::Vector3f>& points) const {
  if (points.empty()) return 0.0;
  const Eigen::Isometry3d T_C_W = CameraPoseInWorld(v, pitch_rad_).inverse();
  int visible = 0;
  for (const Eigen::Vector3f& p : points) visible += Visible(v, T_C_W, p);
  return static_cast<double>(visible) / points.size();
}

std::vector<Pose4> ViewpointSampler::Candidates(const SurfaceClusterInfo& cluster) const {
  std::vector<Pose4> out =
      CandidatesIn(cluster, options_.radius_min_m, options_.radius_max_m, options_.fan_half_angle_rad);
  if (out.empty() && options_.relaxed_radius_min_m < options_.radius_min_m) {
    out = CandidatesIn(cluster, options_.relaxed_radius_min_m, options_.radius_min_m,
                       std::max(options_.fan_half_angle_rad, options_.relaxed_fan_half_angle_rad));
  }
  return out;
}

std::vector<Pose4> ViewpointSampler::CandidatesIn(const SurfaceClusterInfo& cluster, double radius_min_m,
                                                  double radius_max_m, double fan_half_angle_rad) const {
  std::vector<Pose4> out;
  const Eigen::Vector3d c = cluster.centroid_m.cast<double>();
  Eigen::Vector3d n = cluster.normal.cast<double>();
  Eigen::Vector2d horizontal(n.x(), n.y());
  // A roof (normal near vertical) is seen from all around: the fan becomes a full circle.
  const bool roof = horizontal.norm() < 0.5;
  const double fan = roof ? M_PI : fan_half_angle_rad;
  const double base = horizontal.norm() > 1e-6 ? std::atan2(horizontal.y(), horizontal.x()) : 0.0;
  auto lerp = [](double a, double b, int i, int n) { return n == 1 ? 0.5 * (a + b) : a + (b - a) * i / (n - 1); };
  const int angles = roof ? std::max(options_.angle_samples, 8) : options_.angle_samples;
  for (int ir = 0; ir < options_.radius_samples; ++ir) {
    const double r = lerp(radius_min_m, radius_max_m, ir, options_.radius_samples);
    for (int ia = 0; ia < angles; ++ia) {
      const double phi = roof ? base + 2 * M_PI * ia / angles : base + lerp(-fan, fan, ia, angles);
      for (int ih = 0; ih < options_.height_samples; ++ih) {
        // Roof clusters are looked at from above.
        const double dz = roof ? lerp(1.0, options_.height_max_m, ih, options_.height_samples)
                               : lerp(options_.height_min_m, options_.height_max_m, ih, options_.height_samples);
        const Eigen::Vector3d p = c + Eigen::Vector3d(std::cos(phi), std::sin(phi), 0.0) * r + Eigen::Vector3d(0, 0, dz);
        if (!Admissible(p)) continue;
        Pose4 v;
        v.position_m = p;
        v.yaw_rad = std::atan2(c.y() - p.y(), c.x() - p.x());  // centre the cluster
        if (Taken(v)) continue;  // where the drone is or has been: no new view
        out.push_back(v);
      }
    }
  }
  return out;
}

std::vector<ScoredViewpoint> ViewpointSampler::Sample(const SurfaceClusterInfo& cluster,
                                                      const std::vector<Eigen::Vector3f>& points) const {
  std::vector<ScoredViewpoint> out;
  for (const Pose4& v : Candidates(cluster)) out.push_back({v, VisibilityRatio(v, points)});
  const Eigen::Vector3d c = cluster.centroid_m.cast<double>();
  const double ideal = 0.5 * (options_.radius_min_m + options_.radius_max_m);
  std::stable_sort(out.begin(), out.end(), [&](const ScoredViewpoint& a, const ScoredViewpoint& b) {
    if (a.visibility_ratio != b.visibility_ratio) return a.visibility_ratio > b.visibility_ratio;
    const double da = std::abs((a.pose.position_m - c).head<2>().norm() - ideal);
    const double db = std::abs((b.pose.position_m - c).head<2>().norm() - ideal);
    return da < db;
  });
  return out;
}

bool ViewpointSampler::Best(const SurfaceClusterInfo& cluster, const std::vector<Eigen::Vector3f>& points,
                            ScoredViewpoint* best) const {
  const Eigen::Vector3d c = cluster.centroid_m.cast<double>();
  const double ideal = 0.5 * (options_.radius_min_m + options_.radius_max_m);
  // Sample()'s order: more visible points first, then nearer the ideal
  // radius, then the earlier candidate. Counts share the denominator, so
  // comparing them is comparing the ratios. With the candidate's index in
  // the comparison it is a total order: the winner is the same whatever
  // order the candidates are scored in.
  int best_count = -1;
  double best_off = 0.0;
  int best_index = -1;
  auto beats = [&](int count, double off, int index) {
    return count > best_count ||
           (count == best_count && (off < best_off || (off == best_off && index < best_index)));
  };
  // Branch and bound: the points inside a candidate's frustum bound what it
  // can see; candidates are scored from the highest bound down, so a good
  // one comes early and prunes the rest (its sight lines skipped, or cut
  // off once the ones still to check cannot catch up).
  struct Candidate {
    Pose4 pose;
    double off = 0.0;
    int index = 0;
    std::vector<int> in_view;
  };
  std::vector<Candidate> candidates;
  for (const Pose4& v : Candidates(cluster)) {
    Candidate k;
    k.pose = v;
    k.off = std::abs((v.position_m - c).head<2>().norm() - ideal);
    k.index = static_cast<int>(candidates.size());
    const Eigen::Isometry3d T_C_W = CameraPoseInWorld(v, pitch_rad_).inverse();
    for (int i = 0; i < static_cast<int>(points.size()); ++i)
      if (InView(T_C_W, points[i])) k.in_view.push_back(i);
    candidates.push_back(std::move(k));
  }
  std::vector<int> order(candidates.size());
  for (std::size_t i = 0; i < order.size(); ++i) order[i] = static_cast<int>(i);
  std::sort(order.begin(), order.end(), [&](int a, int b) {
    const Candidate &x = candidates[a], &y = candidates[b];
    if (x.in_view.size() != y.in_view.size()) return x.in_view.size() > y.in_view.size();
    if (x.off != y.off) return x.off < y.off;
    return x.index < y.index;
  });
  for (int o : order) {
    const Candidate& k = candidates[o];
    const int bound = static_cast<int>(k.in_view.size());
    if (!beats(bound, k.off, k.index)) break;  // nor any after it: their bounds are no better
    int count = 0;
    for (int i = 0; i < bound; ++i) {
      count += LineOfSight(k.pose.position_m, points[k.in_view[i]].cast<double>());
      if (!beats(count + bound - i - 1, k.off, k.index)) break;
    }
    if (!beats(count, k.off, k.index)) continue;
    best_count = count;
    best_off = k.off;
    best_index = k.index;
  }
  if (best_count < 0) return false;
  best->pose = candidates[best_index].pose;
  best->visibility_ratio = points.empty() ? 0.0 : static_cast<double>(best_count) / points.size();
  return true;
}

}  // namespace predrecon::planner
