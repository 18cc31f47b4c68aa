// Validation of everything that arrives over the predrecon.v1 API.
//
// Each function returns OK or INVALID_ARGUMENT whose message starts with the
// offending field's path (e.g. "config.capture_camera.hfov_rad: ..."), so a
// client can tell what to fix. Services call these before any work and map
// the status straight to the gRPC code. Conversion (proto_convert.h) then
// normalises yaw to (-pi, pi].
//
// Thread-safety: free functions; safe to call concurrently.
#pragma once

#include <cstddef>
#include <string>

#include "absl/status/status.h"
#include "predrecon/v1/geometry.pb.h"
#include "predrecon/v1/map.pb.h"
#include "predrecon/v1/planner.pb.h"
#include "predrecon/v1/spm.pb.h"

namespace predrecon {

struct RequestLimits {
  // Largest point cloud accepted, in points (12 MiB of xyz at the default).
  std::size_t max_points = std::size_t{1} << 20;
  // Longest drone_id / request_id, in characters.
  std::size_t max_id_chars = 128;
};

// Physical bounds on what a request may state (beyond them it is corrupt or
// hostile, and it would size the planner's work): positions lie within the
// world limit kWorldLimit_m (core/geometry.h), the drone's state within these.
inline constexpr double kMaxSpeed_mps = 100.0;
inline constexpr double kMaxAcceleration_mps2 = 1000.0;
inline constexpr double kMaxYawRate_radps = 100.0;
// The dynamic limits a mission may fly with: the time a trajectory takes is its
// length over these, so a limit near zero (1e-260 m/s, from a fuzzer) makes
// every leg last longer than the universe and the optimiser's steps overflow.
inline constexpr double kMinSpeed_mps = 0.01;
inline constexpr double kMinAcceleration_mps2 = 0.01;
inline constexpr double kMinYawRate_radps = 0.001;
// Largest distance-like parameter (radii, cluster sizes, margins, heights).
inline constexpr double kMaxParamDistance_m = 1000.0;

absl::Status ValidateFinite(double value, const std::string& field);
absl::Status ValidateVec3(const v1::Vec3& v, const std::string& field);
// Finite and within the world limit on every axis.
absl::Status ValidatePosition(const v1::Vec3& v, const std::string& field);
// Position finite and within the world limit; yaw finite (any value: it is
// normalised on conversion).
absl::Status ValidatePose(const v1::Pose& pose, const std::string& field);
// Corners within the world limit with min <= max on every axis; `non_empty` asks min < max.
absl::Status ValidateBounds(const v1::Bounds& bounds, const std::string& field, bool non_empty = false);

struct PointCloudLimits {
  std::size_t min_points = 1;
  std::size_t max_points = std::size_t{1} << 20;
};
// Byte lengths a multiple of 12, point count within limits, every coordinate
// finite and within the world limit, normals (if any) one per point, finite
// and of unit length (+-1e-2).
absl::Status ValidatePointCloud(const v1::PointCloud& cloud, const std::string& field,
                                const PointCloudLimits& limits = {});

// Drone and request ids: printable ASCII, at most `max_chars`; `required`
// rejects an empty one.
absl::Status ValidateId(const std::string& id, const std::string& field, std::size_t max_chars,
                        bool required);

// Header checks of a map snapshot (version, encoding, resolution, dimensions,
// sizes) and, when `check_crc`, the payload's CRC (corruption in transit).
absl::Status ValidateSnapshot(const v1::VoxelMapSnapshot& snapshot, const std::string& field,
                              bool check_crc = true);

absl::Status ValidateCameraModel(const v1::CameraModel& camera, const std::string& field);
absl::Status ValidateDynamicLimits(const v1::DynamicLimits& limits, const std::string& field);
absl::Status ValidateMissionConfig(const v1::MissionConfig& config, const std::string& field);
absl::Status ValidatePlannerParams(const v1::PlannerParams& params, const std::string& field);

// The planner's per-drone state (positions within the world limit, radii in
// (0, 100] m, at most kMaxGivenUpRegions regions).
inline constexpr std::size_t kMaxGivenUpRegions = 4096;
absl::Status ValidateMissionState(const v1::MissionState& state, const std::string& field);

absl::Status ValidatePredictRequest(const v1::PredictRequest& request, const RequestLimits& limits = {});
absl::Status ValidatePlanRequest(const v1::PlanRequest& request, const RequestLimits& limits = {});

}  // namespace predrecon
