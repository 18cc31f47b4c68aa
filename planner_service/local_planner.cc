#include "planner_service/local_planner.h"

#include <cmath>
#include <limits>
#include <queue>

namespace predrecon::planner {

absl::Status LocalPlannerOptions::Validate() const {
  if (!(alpha1 >= 0 && alpha1 <= 1)) return absl::InvalidArgumentError("alpha1: must be in [0, 1]");
  if (!(epsilon_d_rad > 0 && epsilon_d_rad < M_PI)) return absl::InvalidArgumentError("epsilon_d_rad: must be in (0, pi)");
  if (!(kappa > 0)) return absl::InvalidArgumentError("kappa: must be > 0");
  if (!(min_quality > 0)) return absl::InvalidArgumentError("min_quality: must be > 0");
  if (viewpoints_per_layer < 1) return absl::InvalidArgumentError("viewpoints_per_layer: must be >= 1");
  if (!(view_distance_m > 0)) return absl::InvalidArgumentError("view_distance_m: must be > 0");
  if (!(max_detour_share >= 1) || !(max_detour_m >= 0)) {
    return absl::InvalidArgumentError("max_detour_share: must be >= 1; max_detour_m: must be >= 0");
  }
  return motion.Validate();
}

TriangulationQuality Quality(const Pose4& v1, const Pose4& v2, double r1, double r2, const Eigen::Vector3d& centroid_m,
                             const Eigen::Vector3d& normal, const LocalPlannerOptions& options) {
  TriangulationQuality q;
  q.s_vis = 0.5 * (r1 + r2);
  const Eigen::Vector3d vec1 = centroid_m - v1.position_m, vec2 = centroid_m - v2.position_m;
  const double d1 = vec1.norm(), d2 = vec2.norm();
  if (d1 < 1e-9 || d2 < 1e-9) return q;
  q.s_dis = std::min(d1, d2) / std::max(d1, d2);
  auto angle = [](const Eigen::Vector3d& a, const Eigen::Vector3d& b) {
    return std::acos(std::clamp(a.normalized().dot(b.normalized()), -1.0, 1.0));
  };
  const double eps = angle(vec1, vec2);
  // Angles between the surface normal and the viewing directions (toward the viewpoints).
  const double eps1 = normal.squaredNorm() > 0 ? angle(normal, -vec1) : 0.0;
  const double eps2 = normal.squaredNorm() > 0 ? angle(normal, -vec2) : 0.0;
  const double x = (eps - options.epsilon_d_rad + eps1 - eps2) / options.kappa;
  q.s_ang = std::exp(-x * x);
  return q;
}

absl::StatusOr<std::vector<int>> ShortestLayeredPath(
    const std::vector<int>& layer_sizes, const std::function<double(int, int, int)>& edge_cost,
    const StopCondition& stop) {
  const int layers = static_cast<int>(layer_sizes.size());
  if (layers < 2 || layer_sizes.front() != 1 || layer_sizes.back() != 1) {
    return absl::InvalidArgumentError("layer_sizes: need >= 2 layers, one node in the first and the last");
  }
  // Node ids: offset of the layer + index.
  std::vector<int> offset(layers + 1, 0);
  for (int k = 0; k < layers; ++k) offset[k + 1] = offset[k] + layer_sizes[k];
  const int n = offset[layers];
  std::vector<double> dist(n, std::numeric_limits<double>::infinity());
  std::vector<int> parent(n, -1), layer_of(n);
  for (int k = 0; k < layers; ++k)
    for (int i = offset[k]; i < offset[k + 1]; ++i) layer_of[i] = k;
  using Entry = std::pair<double, int>;
  std::priority_queue<Entry, std::vector<Entry>, std::greater<Entry>> open;
  dist[0] = 0;
  open.push({0.0, 0});
  const int target = n - 1;
  while (!open.empty()) {
    const auto [d, u] = open.top();
    open.pop();
    if (d > dist[u]) continue;
    if (u == target) break;
    if (absl::Status s = stop.Check("local planning"); !s.ok()) return s;
    const int k = layer_of[u];
    for (int v = offset[k + 1]; v < offset[k + 2]; ++v) {
      const double c = edge_cost(k, u - offset[k], v - offset[k + 1]);
      if (!(c < std::numeric_limits<double>::infinity())) continue;
      if (d + c < dist[v]) {
        dist[v] = d + c;
        parent[v] = u;
        open.push({dist[v], v});
      }
    }
  }
  if (!(dist[target] < std::numeric_limits<double>::infinity())) {
    return absl::NotFoundError("no path through the viewpoint layers");
  }
  std::vector<int> choice(layers);
  for (int u = target; u >= 0; u = parent[u]) choice[layer_of[u]] = u - offset[layer_of[u]];
  return choice;
}

absl::StatusOr<LocalPath> PlanLocalPath(const Pose4& start, const Pose4& goal,
                                        const std::vector<SurfaceClusterInfo>& clusters,
                                        const std::vector<std::vector<Eigen::Vector3f>>& cluster_points,
                                        const ViewpointSampler& sampler, const PathFinder& paths,
                                        const LocalPlannerOptions& options, const StopCondition& stop) {
  if (absl::Status s = options.Validate(); !s.ok()) return s;
  if (cluster_points.size() != clusters.size()) {
    return absl::InvalidArgumentError("cluster_points: one point set per cluster");
  }
  const int nl = static_cast<int>(clusters.size());
  // Layers: {start}, then between clusters k-1 and k (k = 1 .. nl-1), then {goal}.
  std::vector<std::vector<Pose4>> layers = {{start}};
  for (int k = 1; k < nl; ++k) {
    const Eigen::Vector3d a = clusters[k - 1].centroid_m.cast<double>(), b = clusters[k].centroid_m.cast<double>();
    Eigen::Vector3d normal = (clusters[k - 1].normal + clusters[k].normal).cast<double>();
    if (normal.squaredNorm() < 1e-12) normal = Eigen::Vector3d::UnitX();
    normal.normalize();
    const Eigen::Vector3d mid = 0.5 * (a + b);
    const Eigen::Vector3d ideal = mid + normal * options.view_distance_m;
    Eigen::Vector3d lateral = normal.cross(Eigen::Vector3d::UnitZ());
    if (lateral.squaredNorm() < 1e-9) lateral = Eigen::Vector3d::UnitX();
    lateral.normalize();
    std::vector<Pose4> layer;
    const int m = options.viewpoints_per_layer;
    for (int i = 0; i < m; ++i) {
      // A small deterministic lattice around the ideal position: lateral x height.
      const double u = m == 1 ? 0.0 : -1.0 + 2.0 * (i % 4) / 3.0;
      const double w = m <= 4 ? 0.0 : -1.0 + 2.0 * ((i / 4) % 3) / 2.0;
      const Eigen::Vector3d p = ideal + lateral * (u * options.lateral_spread_m) +
                                Eigen::Vector3d::UnitZ() * (w * options.height_spread_m);
      if (!sampler.Admissible(p)) continue;
      Pose4 v;
      v.position_m = p;
      v.yaw_rad = std::atan2(mid.y() - p.y(), mid.x() - p.x());
      layer.push_back(v);
    }
    if (layer.empty()) continue;  // nothing admissible between these clusters: merge the units
    layers.push_back(std::move(layer));
  }
  layers.push_back({goal});
  // Triangulation unit k (between layers k and k + 1) uses cluster min(k, nl - 1).
  auto unit_cluster = [&](int k) { return std::min(k, std::max(nl - 1, 0)); };
  // Visibility ratios per layer node and cluster, cached.
  std::vector<std::vector<double>> r_in(layers.size()), r_out(layers.size());
  for (std::size_t k = 0; k < layers.size(); ++k) {
    for (const Pose4& v : layers[k]) {
      r_in[k].push_back(k > 0 && nl > 0 ? sampler.VisibilityRatio(v, cluster_points[unit_cluster(k - 1)]) : 0.0);
      r_out[k].push_back(k + 1 < layers.size() && nl > 0 ? sampler.VisibilityRatio(v, cluster_points[unit_cluster(k)])
                                                         : 0.0);
    }
  }
  auto motion = [&](const Pose4& a, const Pose4& b) {
    if (!paths.SegmentFree(a.position_m, b.position_m)) return std::numeric_limits<double>::infinity();
    return MotionCost((b.position_m - a.position_m).norm(), a.yaw_rad, b.yaw_rad, options.motion);
  };
  auto edge = [&](int k, int i, int j) {
    const Pose4 &a = layers[k][i], &b = layers[k + 1][j];
    const double cg = motion(a, b);
    if (!(cg < std::numeric_limits<double>::infinity())) return cg;
    if (nl == 0) return cg;
    const SurfaceClusterInfo& c = clusters[unit_cluster(k)];
    const TriangulationQuality q = Quality(a, b, r_out[k][i], r_in[k + 1][j], c.centroid_m.cast<double>(),
                                           c.normal.cast<double>(), options);
    const double mvs = 1.0 / std::max(q.q(), options.min_quality);
    return options.alpha1 * mvs + (1.0 - options.alpha1) * cg;
  };
  std::vector<int> sizes;
  for (const auto& l : layers) sizes.push_back(static_cast<int>(l.size()));
  auto choice = ShortestLayeredPath(sizes, edge, stop);
  if (!choice.ok()) return choice.status();
  LocalPath path;
  for (std::size_t k = 0; k < layers.size(); ++k) path.poses.push_back(layers[k][(*choice)[k]]);
  for (std::size_t k = 0; k + 1 < layers.size(); ++k) {
    path.cost += edge(static_cast<int>(k), (*choice)[k], (*choice)[k + 1]);
    if (nl > 0) {
      const SurfaceClusterInfo& c = clusters[unit_cluster(static_cast<int>(k))];
      path.unit_quality.push_back(Quality(path.poses[k], path.poses[k + 1], r_out[k][(*choice)[k]],
                                          r_in[k + 1][(*choice)[k + 1]], c.centroid_m.cast<double>(),
                                          c.normal.cast<double>(), options)
                                      .q());
    }
  }
  double length = 0.0;
  for (std::size_t k = 1; k < path.poses.size(); ++k)
    length += (path.poses[k].position_m - path.poses[k - 1].position_m).norm();
  if (length > options.max_detour_share * (goal.position_m - start.position_m).norm() + options.max_detour_m) {
    LocalPath straight;
    straight.poses = {start, goal};
    straight.detour_dropped = true;
    return straight;
  }
  return path;
}

}  // namespace predrecon::planner
