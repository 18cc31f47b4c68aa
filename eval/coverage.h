// Coverage of a mission's images, measured on the simulator's ground truth:
// the target's exterior surface sampled uniformly (sim::SampleExteriorSurface)
// and, per sample, the captured images that see it usably for multi-view
// stereo. A sample counts as covered when at least `min_views` images see it
// and two of them see it from directions at least
// `min_triangulation_angle_rad` apart. An image sees a sample when the
// sample lies in its frustum (projects inside the image), within
// [min_range_m, max_range_m] of depth, faces it (angle between the surface
// normal and the direction to the camera at most max_incidence_angle_rad),
// and the ray from the camera centre reaches it unoccluded (an Embree ray
// cast that hits nothing closer than the sample minus occlusion_tolerance_m).
//
// Images are added one at a time, so a running mission can print its coverage
// so far; the final figure is the same as evaluating all images at the end.
//
// Frames: world W, metres. Thread-safety: one thread at a time.
#pragma once

#include <cstdint>
#include <vector>

#include <Eigen/Geometry>

#include "absl/status/status.h"
#include "absl/status/statusor.h"
#include "core/camera.h"
#include "core/geometry.h"
#include "eval/options.h"
#include "sim/renderer.h"
#include "sim/scene.h"

namespace predrecon::eval {

class CoverageEvaluator {
 public:
  // Samples the ground truth of `scene` (rendered by `world`, borrowed, must
  // outlive the evaluator). Errors: those of the options and of
  // SampleExteriorSurface.
  static absl::StatusOr<CoverageEvaluator> Create(const sim::Renderer* world, const sim::Scene& scene,
                                                  const PinholeCamera& camera, const CoverageOptions& options);

  // Counts one image taken with pose T_W_C; returns how many samples became covered.
  int64_t AddView(const Eigen::Isometry3d& T_W_C);

  const PointCloud3f& samples() const { return samples_; }
  // Per sample: covered (true) or not.
  const std::vector<uint8_t>& covered() const { return covered_; }
  int64_t total() const { return static_cast<int64_t>(samples_.size()); }
  int64_t covered_count() const { return covered_count_; }
  int64_t seen_count() const { return seen_count_; }  // by at least one image
  double coverage() const { return total() ? static_cast<double>(covered_count_) / total() : 0.0; }
  double seen_share() const { return total() ? static_cast<double>(seen_count_) / total() : 0.0; }
  const CoverageOptions& options() const { return options_; }
  int64_t views() const { return views_; }

 private:
  CoverageEvaluator() = default;

  const sim::Renderer* world_ = nullptr;
  PinholeCamera camera_;
  CoverageOptions options_;
  PointCloud3f samples_;
  std::vector<uint8_t> covered_;
  std::vector<uint16_t> view_count_;
  std::vector<uint8_t> direction_count_;
  std::vector<uint8_t> wide_;  // two directions at least the triangulation angle apart
  std::vector<Eigen::Vector3f> directions_;  // max_directions per sample
  int64_t covered_count_ = 0;
  int64_t seen_count_ = 0;
  int64_t views_ = 0;
  double cos_min_angle_ = 1.0;
  double cos_max_incidence_ = 0.0;
};

}  // namespace predrecon::eval
