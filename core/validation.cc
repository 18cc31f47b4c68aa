#include "core/validation.h"

#include <zlib.h>

#include <cmath>
#include <cstring>

#include "absl/strings/str_cat.h"
#include "core/proto_convert.h"
#include "core/snapshot_codec.h"
#include "core/status_macros.h"

namespace predrecon {
namespace {

absl::Status Invalid(const std::string& field, const std::string& what) {
  return absl::InvalidArgumentError(absl::StrCat(field, ": ", what));
}

std::string Sub(const std::string& field, const char* name) {
  return field.empty() ? std::string(name) : absl::StrCat(field, ".", name);
}

absl::Status ValidatePositive(double v, const std::string& field) {
  RETURN_IF_ERROR(ValidateFinite(v, field));
  if (v <= 0) return Invalid(field, absl::StrCat("must be > 0, got ", v));
  return absl::OkStatus();
}

absl::Status ValidateNonNegative(double v, const std::string& field) {
  RETURN_IF_ERROR(ValidateFinite(v, field));
  if (v < 0) return Invalid(field, absl::StrCat("must be >= 0, got ", v));
  return absl::OkStatus();
}

absl::Status ValidateInRange(double v, double lo, double hi, const std::string& field) {
  RETURN_IF_ERROR(ValidateFinite(v, field));
  if (v < lo || v > hi) return Invalid(field, absl::StrCat("must be in [", lo, ", ", hi, "], got ", v));
  return absl::OkStatus();
}

// Scans packed float32 triples for a non-finite value or one beyond `limit`;
// returns its index among the floats, or -1.
long FirstOutside(const std::string& bytes, double limit) {
  const std::size_t n = bytes.size() / 4;
  for (std::size_t i = 0; i < n; ++i) {
    float f;
    std::memcpy(&f, bytes.data() + 4 * i, 4);  // little-endian host (see proto_convert.cc)
    if (!std::isfinite(f) || std::abs(f) > limit) return static_cast<long>(i);
  }
  return -1;
}

absl::Status ValidateMagnitude(const v1::Vec3& v, double max_norm, const char* unit, const std::string& field) {
  RETURN_IF_ERROR(ValidateVec3(v, field));
  const double norm = FromProto(v).norm();
  if (norm > max_norm) return Invalid(field, absl::StrCat("magnitude ", norm, " ", unit, " exceeds ", max_norm));
  return absl::OkStatus();
}

// A parameter that must be > 0 and at most `hi`.
absl::Status ValidatePositiveAtMost(double v, double hi, const std::string& field) {
  RETURN_IF_ERROR(ValidatePositive(v, field));
  if (v > hi) return Invalid(field, absl::StrCat("must be <= ", hi, ", got ", v));
  return absl::OkStatus();
}

}  // namespace

absl::Status ValidateFinite(double value, const std::string& field) {
  if (!std::isfinite(value)) return Invalid(field, absl::StrCat("must be finite, got ", value));
  return absl::OkStatus();
}

absl::Status ValidateVec3(const v1::Vec3& v, const std::string& field) {
  RETURN_IF_ERROR(ValidateFinite(v.x(), Sub(field, "x")));
  RETURN_IF_ERROR(ValidateFinite(v.y(), Sub(field, "y")));
  return ValidateFinite(v.z(), Sub(field, "z"));
}

absl::Status ValidatePosition(const v1::Vec3& v, const std::string& field) {
  RETURN_IF_ERROR(ValidateVec3(v, field));
  for (const auto& [value, name] : {std::pair{v.x(), "x"}, {v.y(), "y"}, {v.z(), "z"}}) {
    if (std::abs(value) > kWorldLimit_m) {
      return Invalid(Sub(field, name), absl::StrCat(value, " m is outside the world limit of +-", kWorldLimit_m, " m"));
    }
  }
  return absl::OkStatus();
}

absl::Status ValidatePose(const v1::Pose& pose, const std::string& field) {
  RETURN_IF_ERROR(ValidatePosition(pose.position_m(), Sub(field, "position_m")));
  return ValidateFinite(pose.yaw_rad(), Sub(field, "yaw_rad"));
}

absl::Status ValidateBounds(const v1::Bounds& bounds, const std::string& field, bool non_empty) {
  RETURN_IF_ERROR(ValidatePosition(bounds.min_m(), Sub(field, "min_m")));
  RETURN_IF_ERROR(ValidatePosition(bounds.max_m(), Sub(field, "max_m")));
  const Bounds3d b = FromProto(bounds);
  for (int a = 0; a < 3; ++a) {
    const bool bad = non_empty ? b.min()[a] >= b.max()[a] : b.min()[a] > b.max()[a];
    if (bad) {
      return Invalid(field, absl::StrCat("min_m must be ", non_empty ? "<" : "<=", " max_m on axis ", std::string(1, "xyz"[a]),
                                         " (", b.min()[a], " vs ", b.max()[a], ")"));
    }
  }
  return absl::OkStatus();
}

absl::Status ValidatePointCloud(const v1::PointCloud& cloud, const std::string& field,
                                const PointCloudLimits& limits) {
  const std::string xyz_field = Sub(field, "xyz_f32le");
  if (cloud.xyz_f32le().size() % 12 != 0) {
    return Invalid(xyz_field, absl::StrCat(cloud.xyz_f32le().size(),
                                           " bytes is not a multiple of 12 (3 x float32 per point)"));
  }
  const std::size_t n = PointCount(cloud);
  if (n < limits.min_points) {
    return Invalid(xyz_field, n == 0 ? std::string("is empty")
                                     : absl::StrCat(n, " points, at least ", limits.min_points, " required"));
  }
  if (n > limits.max_points) {
    return Invalid(xyz_field, absl::StrCat(n, " points exceeds the limit of ", limits.max_points));
  }
  if (long i = FirstOutside(cloud.xyz_f32le(), kWorldLimit_m); i >= 0) {
    float f;
    std::memcpy(&f, cloud.xyz_f32le().data() + 4 * i, 4);
    return Invalid(xyz_field, std::isfinite(f) ? absl::StrCat("point ", i / 3, ": ", std::string(1, "xyz"[i % 3]), " = ", f,
                                                              " m is outside the world limit of +-", kWorldLimit_m, " m")
                                               : absl::StrCat("point ", i / 3, " is not finite"));
  }
  if (!cloud.normals_f32le().empty()) {
    const std::string nf = Sub(field, "normals_f32le");
    if (cloud.normals_f32le().size() != cloud.xyz_f32le().size()) {
      return Invalid(nf, absl::StrCat(cloud.normals_f32le().size(), " bytes, expected ",
                                      cloud.xyz_f32le().size(), " (one normal per point)"));
    }
    auto normals = DecodePoints(cloud.normals_f32le(), nf);
    if (!normals.ok()) return normals.status();
    for (std::size_t i = 0; i < normals->size(); ++i) {
      const float len = (*normals)[i].norm();
      if (!std::isfinite(len) || std::abs(len - 1.0f) > 1e-2f) {
        return Invalid(nf, absl::StrCat("normal ", i, " is not a unit vector (length ", len, ")"));
      }
    }
  }
  if (!cloud.confidence_f32le().empty()) {
    const std::string cf = Sub(field, "confidence_f32le");
    if (cloud.confidence_f32le().size() != n * sizeof(float)) {
      return Invalid(cf, absl::StrCat(cloud.confidence_f32le().size(), " bytes, expected ", n * sizeof(float),
                                      " (one float32 per point)"));
    }
    auto confidence = DecodeFloats(cloud.confidence_f32le(), cf);
    if (!confidence.ok()) return confidence.status();
    for (std::size_t i = 0; i < confidence->size(); ++i) {
      const float c = (*confidence)[i];
      if (!(c >= 0.0f && c <= 1.0f)) return Invalid(cf, absl::StrCat("value ", i, " is ", c, ", not in [0, 1]"));
    }
  }
  return absl::OkStatus();
}

absl::Status ValidateId(const std::string& id, const std::string& field, std::size_t max_chars, bool required) {
  if (id.empty()) {
    return required ? Invalid(field, "is required") : absl::OkStatus();
  }
  if (id.size() > max_chars) return Invalid(field, absl::StrCat("longer than ", max_chars, " characters"));
  for (char c : id) {
    if (c < 0x20 || c > 0x7e) return Invalid(field, "must be printable ASCII");
  }
  return absl::OkStatus();
}

absl::Status ValidateSnapshot(const v1::VoxelMapSnapshot& snapshot, const std::string& field, bool check_crc) {
  RETURN_IF_ERROR(ValidateSnapshotHeader(snapshot, field));
  if (check_crc) {
    const uint32_t crc = crc32(0L, reinterpret_cast<const Bytef*>(snapshot.payload().data()),
                               snapshot.payload().size());
    if (crc != snapshot.payload_crc32()) {
      return Invalid(Sub(field, "payload"), "corrupted: CRC-32 does not match payload_crc32");
    }
  }
  return absl::OkStatus();
}

absl::Status ValidateCameraModel(const v1::CameraModel& camera, const std::string& field) {
  if (camera.width_px() < 1 || camera.width_px() > 16384) {
    return Invalid(Sub(field, "width_px"), absl::StrCat("must be in [1, 16384], got ", camera.width_px()));
  }
  if (camera.height_px() < 1 || camera.height_px() > 16384) {
    return Invalid(Sub(field, "height_px"), absl::StrCat("must be in [1, 16384], got ", camera.height_px()));
  }
  for (const auto& [value, name] : {std::pair{camera.hfov_rad(), "hfov_rad"}, {camera.vfov_rad(), "vfov_rad"}}) {
    RETURN_IF_ERROR(ValidateFinite(value, Sub(field, name)));
    if (value <= 0 || value >= M_PI) {
      return Invalid(Sub(field, name), absl::StrCat("must be in (0, pi), got ", value));
    }
  }
  RETURN_IF_ERROR(ValidateNonNegative(camera.min_range_m(), Sub(field, "min_range_m")));
  RETURN_IF_ERROR(ValidateInRange(camera.max_range_m(), 0.0, kMaxParamDistance_m, Sub(field, "max_range_m")));
  if (camera.max_range_m() <= camera.min_range_m()) {
    return Invalid(Sub(field, "max_range_m"), absl::StrCat("must exceed min_range_m (", camera.min_range_m(), ")"));
  }
  return ValidateInRange(camera.pitch_rad(), -M_PI / 2, M_PI / 2, Sub(field, "pitch_rad"));
}

absl::Status ValidateDynamicLimits(const v1::DynamicLimits& limits, const std::string& field) {
  RETURN_IF_ERROR(
      ValidateInRange(limits.max_velocity_mps(), kMinSpeed_mps, kMaxSpeed_mps, Sub(field, "max_velocity_mps")));
  RETURN_IF_ERROR(ValidateInRange(limits.max_acceleration_mps2(), kMinAcceleration_mps2, kMaxAcceleration_mps2,
                                  Sub(field, "max_acceleration_mps2")));
  return ValidateInRange(limits.max_yaw_rate_radps(), kMinYawRate_radps, kMaxYawRate_radps,
                         Sub(field, "max_yaw_rate_radps"));
}

absl::Status ValidateMissionConfig(const v1::MissionConfig& config, const std::string& field) {
  if (!config.has_capture_camera()) return Invalid(Sub(field, "capture_camera"), "is required");
  RETURN_IF_ERROR(ValidateCameraModel(config.capture_camera(), Sub(field, "capture_camera")));
  if (!config.has_depth_camera()) return Invalid(Sub(field, "depth_camera"), "is required");
  RETURN_IF_ERROR(ValidateCameraModel(config.depth_camera(), Sub(field, "depth_camera")));
  if (!config.has_limits()) return Invalid(Sub(field, "limits"), "is required");
  RETURN_IF_ERROR(ValidateDynamicLimits(config.limits(), Sub(field, "limits")));
  if (!config.has_target_bounds()) return Invalid(Sub(field, "target_bounds"), "is required");
  RETURN_IF_ERROR(ValidateBounds(config.target_bounds(), Sub(field, "target_bounds"), /*non_empty=*/true));
  if (config.has_flight_bounds()) {
    RETURN_IF_ERROR(ValidateBounds(config.flight_bounds(), Sub(field, "flight_bounds"), /*non_empty=*/true));
    const Bounds3d flight = FromProto(config.flight_bounds());
    if (!flight.contains(FromProto(config.target_bounds()))) {
      return Invalid(Sub(field, "flight_bounds"), "must contain target_bounds");
    }
  }
  RETURN_IF_ERROR(ValidateInRange(config.safety_margin_m(), 0.0, kMaxParamDistance_m, Sub(field, "safety_margin_m")));
  RETURN_IF_ERROR(ValidateInRange(config.min_height_m(), 0.0, kMaxParamDistance_m, Sub(field, "min_height_m")));
  return ValidateInRange(config.ground_height_m(), -kWorldLimit_m, kWorldLimit_m, Sub(field, "ground_height_m"));
}

absl::Status ValidatePlannerParams(const v1::PlannerParams& p, const std::string& field) {
  if (p.has_beta1()) RETURN_IF_ERROR(ValidateNonNegative(p.beta1(), Sub(field, "beta1")));
  if (p.has_beta2()) RETURN_IF_ERROR(ValidateNonNegative(p.beta2(), Sub(field, "beta2")));
  if (p.has_alpha1()) RETURN_IF_ERROR(ValidateInRange(p.alpha1(), 0.0, 1.0, Sub(field, "alpha1")));
  if (p.has_epsilon_d_rad()) {
    RETURN_IF_ERROR(ValidateInRange(p.epsilon_d_rad(), 0.0, M_PI, Sub(field, "epsilon_d_rad")));
  }
  if (p.has_kappa()) RETURN_IF_ERROR(ValidatePositive(p.kappa(), Sub(field, "kappa")));
  if (p.has_max_global_clusters() && (p.max_global_clusters() < 1 || p.max_global_clusters() > 10000)) {
    return Invalid(Sub(field, "max_global_clusters"), "must be in [1, 10000]");
  }
  // Sizes and distances are bounded by what a flight can use: they size the work a request causes.
  if (p.has_cluster_size_m()) {
    RETURN_IF_ERROR(ValidatePositiveAtMost(p.cluster_size_m(), kMaxParamDistance_m, Sub(field, "cluster_size_m")));
  }
  if (p.has_cluster_normal_angle_rad()) {
    RETURN_IF_ERROR(ValidateInRange(p.cluster_normal_angle_rad(), 0.0, M_PI, Sub(field, "cluster_normal_angle_rad")));
  }
  if (p.has_view_radius_min_m()) {
    RETURN_IF_ERROR(ValidatePositiveAtMost(p.view_radius_min_m(), kMaxParamDistance_m, Sub(field, "view_radius_min_m")));
  }
  if (p.has_view_radius_max_m()) {
    RETURN_IF_ERROR(ValidatePositiveAtMost(p.view_radius_max_m(), kMaxParamDistance_m, Sub(field, "view_radius_max_m")));
  }
  if (p.has_view_radius_min_m() && p.has_view_radius_max_m() && p.view_radius_max_m() < p.view_radius_min_m()) {
    return Invalid(Sub(field, "view_radius_max_m"), "must be >= view_radius_min_m");
  }
  if (p.has_view_fan_angle_rad()) {
    RETURN_IF_ERROR(ValidateInRange(p.view_fan_angle_rad(), 0.0, M_PI, Sub(field, "view_fan_angle_rad")));
  }
  if (p.has_view_height_range_m()) {
    RETURN_IF_ERROR(ValidateInRange(p.view_height_range_m(), 0.0, kMaxParamDistance_m, Sub(field, "view_height_range_m")));
  }
  if (p.has_viewpoints_per_cluster() && (p.viewpoints_per_cluster() < 1 || p.viewpoints_per_cluster() > 10000)) {
    return Invalid(Sub(field, "viewpoints_per_cluster"), "must be in [1, 10000]");
  }
  if (p.has_known_free_radius_m()) {
    RETURN_IF_ERROR(ValidateInRange(p.known_free_radius_m(), 0.0, kMaxParamDistance_m, Sub(field, "known_free_radius_m")));
  }
  if (p.has_min_prediction_confidence()) {
    RETURN_IF_ERROR(ValidateInRange(p.min_prediction_confidence(), 0.0, 1.0, Sub(field, "min_prediction_confidence")));
  }
  if (p.has_tail_min_prediction_confidence()) {
    RETURN_IF_ERROR(ValidateInRange(p.tail_min_prediction_confidence(), 0.0, 1.0,
                                    Sub(field, "tail_min_prediction_confidence")));
  }
  if (p.has_atsp_time_budget_ms()) {
    RETURN_IF_ERROR(ValidatePositive(p.atsp_time_budget_ms(), Sub(field, "atsp_time_budget_ms")));
  }
  if (p.has_astar_time_budget_ms()) {
    RETURN_IF_ERROR(ValidatePositive(p.astar_time_budget_ms(), Sub(field, "astar_time_budget_ms")));
  }
  return absl::OkStatus();
}

// At most `max` positions, each within the world limit.
absl::Status ValidatePositions(const google::protobuf::RepeatedPtrField<v1::Vec3>& positions, std::size_t max,
                               const std::string& field) {
  if (positions.size() > static_cast<int>(max)) return Invalid(field, absl::StrCat("more than ", max, " entries"));
  for (int i = 0; i < positions.size(); ++i) {
    RETURN_IF_ERROR(ValidatePosition(positions[i], absl::StrCat(field, "[", i, "]")));
  }
  return absl::OkStatus();
}

absl::Status ValidateMissionState(const v1::MissionState& state, const std::string& field) {
  if (state.given_up_size() > static_cast<int>(kMaxGivenUpRegions)) {
    return Invalid(Sub(field, "given_up"), absl::StrCat(state.given_up_size(), " regions exceeds ", kMaxGivenUpRegions));
  }
  for (int i = 0; i < state.given_up_size(); ++i) {
    const v1::GivenUpRegion& r = state.given_up(i);
    const std::string f = absl::StrCat(Sub(field, "given_up"), "[", i, "]");
    RETURN_IF_ERROR(ValidatePosition(r.centroid_m(), Sub(f, "centroid_m")));
    RETURN_IF_ERROR(ValidateInRange(r.radius_m(), 0.0, 100.0, Sub(f, "radius_m")));
    if (!v1::GiveUpReason_IsValid(r.reason())) return Invalid(Sub(f, "reason"), absl::StrCat("unknown value ", r.reason()));
    RETURN_IF_ERROR(ValidateFinite(r.time_s(), Sub(f, "time_s")));
  }
  if (state.has_target()) {
    RETURN_IF_ERROR(ValidatePosition(state.target_centroid_m(), Sub(field, "target_centroid_m")));
    RETURN_IF_ERROR(ValidatePose(state.target_view(), Sub(field, "target_view")));
  }
  RETURN_IF_ERROR(ValidatePositions(state.no_viewpoint_m(), kMaxGivenUpRegions, Sub(field, "no_viewpoint_m")));
  RETURN_IF_ERROR(ValidatePositions(state.tour_m(), kMaxGivenUpRegions, Sub(field, "tour_m")));
  if (state.attempts_size() > static_cast<int>(kMaxGivenUpRegions)) {
    return Invalid(Sub(field, "attempts"), absl::StrCat("more than ", kMaxGivenUpRegions, " entries"));
  }
  for (int i = 0; i < state.attempts_size(); ++i) {
    RETURN_IF_ERROR(
        ValidatePosition(state.attempts(i).centroid_m(), absl::StrCat(Sub(field, "attempts"), "[", i, "].centroid_m")));
  }
  RETURN_IF_ERROR(ValidateFinite(state.frontier_gain_time_s(), Sub(field, "frontier_gain_time_s")));
  RETURN_IF_ERROR(ValidateFinite(state.coverage_gain_time_s(), Sub(field, "coverage_gain_time_s")));
  if (state.views_taken_size() > static_cast<int>(kMaxGivenUpRegions)) {
    return Invalid(Sub(field, "views_taken"), absl::StrCat("more than ", kMaxGivenUpRegions, " entries"));
  }
  for (int i = 0; i < state.views_taken_size(); ++i) {
    RETURN_IF_ERROR(ValidatePose(state.views_taken(i), absl::StrCat(Sub(field, "views_taken"), "[", i, "]")));
  }
  if (state.cover_views_size() > static_cast<int>(kMaxGivenUpRegions)) {
    return Invalid(Sub(field, "cover_views"), absl::StrCat("more than ", kMaxGivenUpRegions, " entries"));
  }
  for (int i = 0; i < state.cover_views_size(); ++i) {
    const std::string at = absl::StrCat(Sub(field, "cover_views"), "[", i, "]");
    RETURN_IF_ERROR(ValidatePosition(state.cover_views(i).start_m(), Sub(at, "start_m")));
    RETURN_IF_ERROR(ValidatePosition(state.cover_views(i).end_m(), Sub(at, "end_m")));
    RETURN_IF_ERROR(ValidateFinite(state.cover_views(i).yaw_rad(), Sub(at, "yaw_rad")));
  }
  if (state.recent_coverage_size() > static_cast<int>(kMaxGivenUpRegions)) {
    return Invalid(Sub(field, "recent_coverage"), absl::StrCat("more than ", kMaxGivenUpRegions, " entries"));
  }
  for (int i = 0; i < state.recent_coverage_size(); ++i) {
    RETURN_IF_ERROR(ValidateFinite(state.recent_coverage(i).time_s(),
                                   absl::StrCat(Sub(field, "recent_coverage"), "[", i, "].time_s")));
  }
  return absl::OkStatus();
}

absl::Status ValidatePredictRequest(const v1::PredictRequest& request, const RequestLimits& limits) {
  RETURN_IF_ERROR(ValidateId(request.drone_id(), "drone_id", limits.max_id_chars, /*required=*/true));
  RETURN_IF_ERROR(ValidateId(request.request_id(), "request_id", limits.max_id_chars, /*required=*/false));
  if (!request.has_partial_surface()) return Invalid("partial_surface", "is required");
  RETURN_IF_ERROR(ValidatePointCloud(request.partial_surface(), "partial_surface", {1, limits.max_points}));
  if (request.has_pose()) RETURN_IF_ERROR(ValidatePose(request.pose(), "pose"));
  return absl::OkStatus();
}

absl::Status ValidatePlanRequest(const v1::PlanRequest& request, const RequestLimits& limits) {
  RETURN_IF_ERROR(ValidateId(request.drone_id(), "drone_id", limits.max_id_chars, /*required=*/true));
  RETURN_IF_ERROR(ValidateId(request.request_id(), "request_id", limits.max_id_chars, /*required=*/false));
  if (!v1::PlanMode_IsValid(request.mode())) {
    return Invalid("mode", absl::StrCat("unknown value ", request.mode()));
  }
  if (!request.has_map()) return Invalid("map", "is required");
  RETURN_IF_ERROR(ValidateSnapshot(request.map(), "map"));
  if (request.has_predicted_surface() && !request.predicted_surface().xyz_f32le().empty()) {
    RETURN_IF_ERROR(ValidatePointCloud(request.predicted_surface(), "predicted_surface", {1, limits.max_points}));
  } else if (request.predicted_surface().xyz_f32le().empty() && !request.predicted_surface().normals_f32le().empty()) {
    return Invalid("predicted_surface.normals_f32le", "given without points");
  } else if (request.predicted_surface().xyz_f32le().empty() &&
             !request.predicted_surface().confidence_f32le().empty()) {
    return Invalid("predicted_surface.confidence_f32le", "given without points");
  }
  if (!request.has_pose()) return Invalid("pose", "is required");
  RETURN_IF_ERROR(ValidatePose(request.pose(), "pose"));
  RETURN_IF_ERROR(ValidateMagnitude(request.velocity_mps(), kMaxSpeed_mps, "m/s", "velocity_mps"));
  RETURN_IF_ERROR(ValidateMagnitude(request.acceleration_mps2(), kMaxAcceleration_mps2, "m/s^2", "acceleration_mps2"));
  RETURN_IF_ERROR(ValidateVec3(request.last_global_direction(), "last_global_direction"));
  const double dir_norm = FromProto(request.last_global_direction()).norm();
  if (dir_norm != 0.0 && std::abs(dir_norm - 1.0) > 1e-3) {
    return Invalid("last_global_direction", absl::StrCat("must be a unit vector or zero, length ", dir_norm));
  }
  if (!request.has_config()) return Invalid("config", "is required");
  RETURN_IF_ERROR(ValidateMissionConfig(request.config(), "config"));
  RETURN_IF_ERROR(ValidatePlannerParams(request.params(), "params"));
  RETURN_IF_ERROR(ValidateMissionState(request.state(), "state"));
  return ValidateFinite(request.time_s(), "time_s");
}

}  // namespace predrecon
