// MissionOptions: validation, and what a mission derives from them (the
// config as flown, the start, the map's extent).
#include <algorithm>
#include <cmath>

#include "client/mission.h"
#include "core/proto_convert.h"

namespace predrecon::client {

const char* PriorSourceName(PriorSource source) {
  switch (source) {
    case PriorSource::kPredicted: return "predicted";
    case PriorSource::kObservedMap: return "observed_map";
    case PriorSource::kOrbitMap: return "orbit_map";
  }
  return "unknown";
}

absl::Status MissionOptions::Validate() const {
  if (resume && plan) return absl::InvalidArgumentError("resume: an offline plan is flown again from its start, not resumed");
  if (plan && (!start_pose || orbit_first)) {
    return absl::InvalidArgumentError("plan: needs start_pose (the plan's start) and no orbit_first");
  }
  if (prior == PriorSource::kOrbitMap && !orbit_first) {
    return absl::InvalidArgumentError("prior: orbit_map needs orbit_first (the coarse model comes from the orbit)");
  }
  if (!(orbit.standoff_m > 0 && orbit.height_share > 0 && orbit.speed_share > 0 && orbit.speed_share <= 1)) {
    return absl::InvalidArgumentError("orbit: standoff_m and height_share must be > 0, speed_share in (0, 1]");
  }
  if (!std::isfinite(start_azimuth_rad)) return absl::InvalidArgumentError("start_azimuth_rad: must be finite");
  if (!(timeline_period_s > 0)) return absl::InvalidArgumentError("timeline_period_s: must be > 0");
  auto positive = [](double v) { return std::isfinite(v) && v > 0; };
  auto non_negative = [](double v) { return std::isfinite(v) && v >= 0; };
  if (drone_id.empty() || drone_id.size() > 128) return absl::InvalidArgumentError("drone_id: 1-128 characters");
  if (out_dir.empty()) return absl::InvalidArgumentError("out_dir: must not be empty");
  if (!positive(max_flight_time_s)) return absl::InvalidArgumentError("max_flight_time_s: must be > 0");
  if (!non_negative(max_path_length_m) || !non_negative(max_wall_time_s) || max_cycles < 0 || max_failed_cycles < 0) {
    return absl::InvalidArgumentError("max_path_length_m, max_wall_time_s, max_cycles, max_failed_cycles: must be >= 0");
  }
  if (!positive(planner_outage_s)) return absl::InvalidArgumentError("planner_outage_s: must be > 0");
  if (!positive(planner_retry_initial_s) || !(planner_retry_max_s >= planner_retry_initial_s) ||
      !std::isfinite(planner_retry_max_s)) {
    return absl::InvalidArgumentError("planner_retry_initial_s, planner_retry_max_s: must be > 0, the max >= the initial");
  }
  if (!positive(replan_period_s)) return absl::InvalidArgumentError("replan_period_s: must be > 0");
  if (!positive(goal_reached_m)) return absl::InvalidArgumentError("goal_reached_m: must be > 0");
  if (!positive(hover_before_replan_s)) return absl::InvalidArgumentError("hover_before_replan_s: must be > 0");
  if (!positive(plan_timeout_s) || !positive(predict_timeout_s)) {
    return absl::InvalidArgumentError("plan_timeout_s, predict_timeout_s: must be > 0");
  }
  if (!positive(predict_period_s)) return absl::InvalidArgumentError("predict_period_s: must be > 0");
  if (!(prediction_change_share >= 0 && prediction_change_share <= 1)) {
    return absl::InvalidArgumentError("prediction_change_share: must be in [0, 1]");
  }
  if (spm_input_points < 1 || spm_input_points > (1 << 20)) {
    return absl::InvalidArgumentError("spm_input_points: must be in [1, 1048576]");
  }
  if (!non_negative(compute_time_scale)) return absl::InvalidArgumentError("compute_time_scale: must be >= 0");
  if (!non_negative(safety.horizon_s) || !positive(safety.step_s) || !positive(safety.clearance_m)) {
    return absl::InvalidArgumentError("safety: horizon_s must be >= 0, step_s and clearance_m > 0");
  }
  if (!non_negative(plan_latency_s) || !non_negative(predict_latency_s)) {
    return absl::InvalidArgumentError("plan_latency_s, predict_latency_s: must be >= 0");
  }
  if (!(sim_step_s > 0 && sim_step_s <= 0.2)) return absl::InvalidArgumentError("sim_step_s: must be in (0, 0.2]");
  if (!(depth_period_s >= sim_step_s) || !std::isfinite(depth_period_s)) {
    return absl::InvalidArgumentError("depth_period_s: must be finite and >= sim_step_s");
  }
  if (depth_pixel_stride < 1 || depth_pixel_stride > 16) {
    return absl::InvalidArgumentError("depth_pixel_stride: must be in [1, 16]");
  }
  if (!non_negative(max_stall_s)) return absl::InvalidArgumentError("max_stall_s: must be >= 0");
  if (!non_negative(map_margin_m)) return absl::InvalidArgumentError("map_margin_m: must be >= 0");
  if (!(map_resolution_m >= 0.02 && map_resolution_m <= 1.0)) {
    return absl::InvalidArgumentError("map_resolution_m: must be in [0.02, 1]");
  }
  if (!non_negative(start_standoff_m) || !non_negative(takeoff_height_m)) {
    return absl::InvalidArgumentError("start_standoff_m, takeoff_height_m: must be >= 0");
  }
  if (!(initial_look_rad >= 0 && initial_look_rad <= 2 * M_PI)) {
    return absl::InvalidArgumentError("initial_look_rad: must be in [0, 2 pi]");
  }
  if (start_pose && (!start_pose->position_m.allFinite() || !std::isfinite(start_pose->yaw_rad))) {
    return absl::InvalidArgumentError("start_pose: must be finite");
  }
  if (absl::Status s = capture.Validate(); !s.ok()) return s;
  if (absl::Status s = coverage.Validate(); !s.ok()) return s;
  if (write_pictures && (pictures.width_px < 64 || pictures.height_px < 64 || pictures.width_px > 8192 ||
                         pictures.height_px > 8192 || !(pictures.hfov_rad > 0 && pictures.hfov_rad < M_PI))) {
    return absl::InvalidArgumentError("pictures: width and height in [64, 8192], hfov in (0, pi)");
  }
  if (prediction_every < 0) return absl::InvalidArgumentError("prediction_every: must be >= 0");
  if (!positive(trajectory_period_s)) return absl::InvalidArgumentError("trajectory_period_s: must be > 0");
  if (!non_negative(progress_period_s)) return absl::InvalidArgumentError("progress_period_s: must be >= 0");
  if (!config.has_target_bounds() || !config.has_flight_bounds()) {
    return absl::InvalidArgumentError("config: needs target_bounds and flight_bounds (see MissionConfigForScene)");
  }
  return absl::OkStatus();
}

Bounds3d MissionMapBounds(const v1::MissionConfig& config, double margin_m) {
  const Bounds3d flight = FromProto(config.flight_bounds());
  return Bounds3d(flight.min() - Eigen::Vector3d(margin_m, margin_m, 0.0),
                  flight.max() + Eigen::Vector3d::Constant(margin_m));
}

Pose4 MissionStartPose(const v1::MissionConfig& config, double azimuth_rad, double standoff_m) {
  const Bounds3d target = FromProto(config.target_bounds());
  // Along the azimuth, standoff_m beyond where the ray leaves the footprint.
  const Eigen::Vector2d u(std::cos(azimuth_rad), std::sin(azimuth_rad));
  const Eigen::Vector2d half = 0.5 * target.sizes().head<2>();
  const double exit = std::min(std::abs(u.x()) > 1e-9 ? half.x() / std::abs(u.x()) : 1e18,
                               std::abs(u.y()) > 1e-9 ? half.y() / std::abs(u.y()) : 1e18);
  const Eigen::Vector2d xy = target.center().head<2>() + u * (exit + standoff_m);
  Pose4 start;
  start.position_m = {xy.x(), xy.y(), config.ground_height_m() + 0.3};
  const Eigen::Vector3d to = target.center() - start.position_m;
  start.yaw_rad = std::atan2(to.y(), to.x());
  return start;
}

v1::MissionConfig MissionConfigAsFlown(const MissionOptions& options) {
  v1::MissionConfig config = options.config;
  const v1::CameraModel cap = config.capture_camera();
  config.mutable_capture_camera()->set_width_px(options.capture.width_px);
  config.mutable_capture_camera()->set_height_px(options.capture.height_px);
  if (options.depth_fov_from_capture) {
    v1::CameraModel* depth = config.mutable_depth_camera();
    depth->set_hfov_rad(cap.hfov_rad());
    depth->set_vfov_rad(cap.vfov_rad());
    depth->set_pitch_rad(cap.pitch_rad());
    // Square pixels at the configured width.
    depth->set_height_px(static_cast<uint32_t>(std::max(
        1.0, std::round(depth->width_px() * std::tan(0.5 * cap.vfov_rad()) / std::tan(0.5 * cap.hfov_rad())))));
  }
  return config;
}

v1::MissionConfig MissionConfigForTarget(const Bounds3d& b, v1::MissionConfig base, double margin_xy_m,
                                         double margin_z_m) {
  *base.mutable_target_bounds() = ToProto(b);
  const Eigen::Vector3d lo(b.min().x() - margin_xy_m, b.min().y() - margin_xy_m, base.ground_height_m());
  const Eigen::Vector3d hi(b.max().x() + margin_xy_m, b.max().y() + margin_xy_m, b.max().z() + margin_z_m);
  *base.mutable_flight_bounds() = ToProto(Bounds3d(lo, hi));
  return base;
}

PinholeCamera CaptureCameraModel(const v1::MissionConfig& flown) {
  const v1::CameraModel& cap = flown.capture_camera();
  return PinholeCamera::FromFov(static_cast<int>(cap.width_px()), static_cast<int>(cap.height_px()), cap.hfov_rad(),
                                cap.vfov_rad(), cap.min_range_m(), cap.max_range_m());
}

}  // namespace predrecon::client
