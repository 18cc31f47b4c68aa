// The interface the Planner service calls (Section V of the paper). The
// hierarchical planner implements it (issue 5); until then the service runs
// with UnavailablePlanner and says so.
//
// Configuration and results use the API's messages (v1::MissionConfig,
// v1::PlannerParams, v1::PlanResponse): protobuf, not gRPC, so the
// configuration round-trips through *.textproto files unchanged.
// Implementations must be thread-safe. They may cache what they derive from
// a drone's inputs (the hierarchical planner keeps each drone's decoded map,
// ESDF and internal space, drone_cache.h), but a plan must depend only on the
// request: the same input gives the same plan with or without the cache.
#pragma once

#include <memory>
#include <string>

#include "absl/status/statusor.h"
#include "core/geometry.h"
#include "core/snapshot_codec.h"
#include "core/stop_condition.h"
#include "predrecon/v1/planner.pb.h"

namespace predrecon::planner {

struct PlanInput {
  std::string drone_id;
  std::string request_id;
  SnapshotContent map;                // decoded and checked
  uint32_t map_crc32 = 0;             // the snapshot's payload_crc32 (0: unknown); with drone_id and map.map_version the cache key
  double decode_ms = 0.0;             // what decoding the snapshot cost
  PointCloud3f predicted_surface;     // M_P; empty: explore
  Pose4 pose;                         // yaw normalised
  Eigen::Vector3d velocity_mps = Eigen::Vector3d::Zero();
  Eigen::Vector3d acceleration_mps2 = Eigen::Vector3d::Zero();
  Eigen::Vector3d last_global_direction = Eigen::Vector3d::Zero();  // unit or zero
  v1::MissionConfig config;
  v1::PlannerParams params;
  v1::PlanMode mode = v1::PLAN_MODE_UNSPECIFIED;
  double time_s = 0.0;
  v1::MissionState state;             // what the previous response returned
};

class Planner {
 public:
  virtual ~Planner() = default;
  // A plan, or a status: DEADLINE_EXCEEDED / CANCELLED through `stop` when
  // nothing usable was found in time (a usable partial result comes back as
  // PLAN_STATUS_APPROXIMATE instead), INTERNAL on a failure inside.
  virtual absl::StatusOr<v1::PlanResponse> Plan(const PlanInput& input, const StopCondition& stop) = 0;
};

// A planner that answers every call with UNIMPLEMENTED and `reason`.
std::unique_ptr<Planner> MakeUnavailablePlanner(std::string reason);

}  // namespace predrecon::planner
