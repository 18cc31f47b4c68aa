// Ground-truth coverage of the captured images.
#include "eval/coverage.h"

#include <cmath>

#include "sim/ground_truth.h"

namespace predrecon::eval {

absl::Status CoverageOptions::Validate() const {
  if (!(points_per_m2 > 0) || !std::isfinite(points_per_m2)) {
    return absl::InvalidArgumentError("coverage points_per_m2: must be > 0");
  }
  if (min_views < 1 || min_views > 1000) return absl::InvalidArgumentError("coverage min_views: must be in [1, 1000]");
  if (!(min_triangulation_angle_rad >= 0 && min_triangulation_angle_rad < M_PI)) {
    return absl::InvalidArgumentError("coverage min_triangulation_angle_rad: must be in [0, pi)");
  }
  if (!(max_incidence_angle_rad > 0 && max_incidence_angle_rad <= M_PI)) {
    return absl::InvalidArgumentError("coverage max_incidence_angle_rad: must be in (0, pi]");
  }
  if (!(min_range_m >= 0) || !std::isfinite(max_range_m) || (max_range_m > 0 && max_range_m <= min_range_m)) {
    return absl::InvalidArgumentError("coverage min_range_m, max_range_m: need 0 <= min < max (or max <= 0)");
  }
  if (!(occlusion_tolerance_m >= 0)) return absl::InvalidArgumentError("coverage occlusion_tolerance_m: must be >= 0");
  if (max_directions < 2 || max_directions > 255) {
    return absl::InvalidArgumentError("coverage max_directions: must be in [2, 255]");
  }
  return absl::OkStatus();
}

absl::StatusOr<CoverageEvaluator> CoverageEvaluator::Create(const sim::Renderer* world, const sim::Scene& scene,
                                                            const PinholeCamera& camera,
                                                            const CoverageOptions& options) {
  if (absl::Status s = options.Validate(); !s.ok()) return s;
  if (world == nullptr) return absl::InvalidArgumentError("coverage: no world to ray cast in");
  CoverageEvaluator e;
  e.world_ = world;
  e.camera_ = camera;
  e.options_ = options;
  if (e.options_.max_range_m <= 0) e.options_.max_range_m = camera.max_range_m;
  sim::SurfaceSamplingOptions sampling;
  sampling.points_per_m2 = options.points_per_m2;
  sampling.seed = options.seed;
  auto samples = sim::SampleExteriorSurface(*world, scene.target, sampling);
  if (!samples.ok()) return samples.status();
  e.samples_ = std::move(*samples);
  const std::size_t n = e.samples_.size();
  e.covered_.assign(n, 0);
  e.view_count_.assign(n, 0);
  e.direction_count_.assign(n, 0);
  e.wide_.assign(n, 0);
  e.directions_.assign(n * options.max_directions, Eigen::Vector3f::Zero());
  e.cos_min_angle_ = std::cos(options.min_triangulation_angle_rad);
  e.cos_max_incidence_ = std::cos(options.max_incidence_angle_rad);
  return e;
}

int64_t CoverageEvaluator::AddView(const Eigen::Isometry3d& T_W_C) {
  ++views_;
  const Eigen::Isometry3d T_C_W = T_W_C.inverse();
  const Eigen::Vector3d eye = T_W_C.translation();
  const int max_dirs = options_.max_directions;
  int64_t newly = 0;
  for (std::size_t i = 0; i < samples_.size(); ++i) {
    if (covered_[i]) continue;
    const Eigen::Vector3d p = samples_.points_m[i].cast<double>();
    const Eigen::Vector3d p_C = T_C_W * p;
    if (p_C.z() < options_.min_range_m || p_C.z() > options_.max_range_m) continue;
    Eigen::Vector2d uv;
    if (!camera_.Project(p_C, &uv)) continue;
    const Eigen::Vector3d to_eye = eye - p;
    const double dist = to_eye.norm();
    if (dist < 1e-6) continue;
    const Eigen::Vector3d dir = to_eye / dist;
    if (samples_.has_normals() && samples_.normals[i].cast<double>().dot(dir) < cos_max_incidence_) continue;
    const auto hit = world_->Raycast(eye, -dir, dist);
    if (hit && hit->distance_m < dist - options_.occlusion_tolerance_m) continue;
    // Seen by this image.
    if (view_count_[i] == 0) ++seen_count_;
    if (view_count_[i] < 65535) ++view_count_[i];
    const Eigen::Vector3f d = dir.cast<float>();
    Eigen::Vector3f* dirs = &directions_[i * max_dirs];
    for (int k = 0; k < direction_count_[i] && !wide_[i]; ++k) wide_[i] = dirs[k].dot(d) <= cos_min_angle_;
    if (direction_count_[i] < max_dirs) dirs[direction_count_[i]++] = d;
    if (view_count_[i] >= options_.min_views && (wide_[i] || options_.min_triangulation_angle_rad == 0)) {
      covered_[i] = 1;
      ++covered_count_;
      ++newly;
    }
  }
  return newly;
}

}  // namespace predrecon::eval
