// The seams between the mission loop (client/mission.h) and what it flies:
// the vehicle, its clock, its depth camera and its capture camera, and the
// evaluation that only a simulation can do. The simulator is one
// implementation of them (client/sim_platform.h); a real vehicle behind ROS or
// an autopilot link is another. The loop knows nothing else of either.
//
// Frames and units: world W (z up, metres, yaw about +z, radians); mission
// time in seconds, as the clock tells it.
// Thread-safety: the loop calls every interface from its one thread.
#pragma once

#include <optional>
#include <string>
#include <vector>

#include <Eigen/Core>
#include <Eigen/Geometry>

#include "absl/status/status.h"
#include "absl/status/statusor.h"
#include "core/camera.h"
#include "core/geometry.h"
#include "core/image.h"
#include "core/reference.h"
#include "predrecon/v1/planner.pb.h"

namespace predrecon {
class VoxelMap;
}  // namespace predrecon

namespace predrecon::client {

class JsonWriter;

// The vehicle's dynamic limits, as its controller enforces them.
struct VehicleLimits {
  double v_max_mps = 0.0;
  double a_max_mps2 = 0.0;
  double yaw_rate_max_radps = 0.0;
};

// The vehicle's estimated state (odometry), at time_s of mission time.
struct VehicleState {
  double time_s = 0.0;
  Eigen::Vector3d position_m = Eigen::Vector3d::Zero();
  Eigen::Vector3d velocity_mps = Eigen::Vector3d::Zero();
  double yaw_rad = 0.0;

  Pose4 pose() const { return {position_m, yaw_rad}; }
};

// A contact with the world the vehicle reports: the simulator's ground truth,
// a real vehicle's crash detector (or none).
struct Contact {
  double time_s = 0.0;
  Eigen::Vector3d position_m = Eigen::Vector3d::Zero();
  bool is_ground = false;
};

// The vehicle: its state, and the command to track a reference (a planned
// trajectory, the take-off sequence, a point to hold) from now on. A real
// vehicle streams the reference's setpoints to its controller.
class Vehicle {
 public:
  virtual ~Vehicle() = default;
  virtual VehicleState state() const = 0;
  virtual VehicleLimits limits() const = 0;
  // From now on, track `reference` (a function of mission time).
  virtual void Track(Reference reference) = 0;
  // Contacts that began since the last call, oldest first.
  virtual std::vector<Contact> TakeContacts() { return {}; }
  // Going on with an interrupted mission: the vehicle as it was last seen (at
  // rest, holding). A simulated vehicle is put there and its clock set to
  // last.time_s; a real one is where it is, and its own state stands.
  virtual absl::Status Restore(const VehicleState& last) { return absl::OkStatus(); }
};

// Mission time. A simulation steps its world; a real vehicle's clock waits.
class MissionClock {
 public:
  virtual ~MissionClock() = default;
  virtual double now_s() const = 0;
  // Lets dt_s (> 0) of mission time pass while the vehicle tracks its
  // reference and the sensors run.
  virtual absl::Status Advance(double dt_s) = 0;
};

// The mapping camera: depth frames, each with its intrinsics and the
// camera's pose in the world when it was taken.
class DepthSource {
 public:
  virtual ~DepthSource() = default;
  // The frames taken since the last call, oldest first (none is fine).
  virtual absl::StatusOr<std::vector<DepthFrame>> TakeFrames() = 0;
};

// The camera whose images go to multi-view stereo.
class CaptureCamera {
 public:
  virtual ~CaptureCamera() = default;
  // Takes an image now, the vehicle at `pose`. With `pixels` false the
  // caller keeps only the pose (no image files): nullopt is fine.
  virtual absl::StatusOr<std::optional<ColorImage>> Take(const Pose4& pose, bool pixels) = 0;
};

// Evaluation only a simulation can do (coverage of the true surface,
// pictures of the true mesh); absent on a real vehicle.
class MissionEvaluator {
 public:
  virtual ~MissionEvaluator() = default;
  // One captured image with camera pose T_W_C.
  virtual void AddView(const Eigen::Isometry3d& T_W_C) = 0;
  // Share of the true surface covered so far, in [0, 1].
  virtual double coverage() const = 0;
  // report.json's coverage fields; `min_viewable_normal_z` bounds the
  // surface a capture view can see (core/camera.h, LowestViewableNormalZ).
  virtual void Report(double min_viewable_normal_z, JsonWriter* json) const = 0;
  // Pictures of the flight over the true scene into `folder`.
  virtual absl::Status WritePictures(const std::vector<Eigen::Vector3d>& path_m,
                                     const std::vector<Eigen::Vector3d>& captures_m, const std::string& caption,
                                     const std::string& folder) = 0;
};

// Told what the mission knows as it goes (a ROS bridge publishes it for
// RViz); every method may be left as it is.
class MissionListener {
 public:
  virtual ~MissionListener() = default;
  // A new surface M_P for the planner (a prediction, or the map's surface).
  virtual void OnPrediction(const PointCloud3f& surface) {}
  // The map as the planner got it in the cycle just done, and its answer
  // (null when the call failed).
  virtual void OnCycle(const VoxelMap& map, const v1::PlanResponse* response) {}
};

// What one mission flies with; borrowed, they outlive the mission.
struct MissionPlatform {
  std::string world;  // what is flown around (a scene's name, a site): logs, report, recording
  Vehicle* vehicle = nullptr;
  MissionClock* clock = nullptr;
  DepthSource* depth = nullptr;
  CaptureCamera* camera = nullptr;
  MissionEvaluator* evaluator = nullptr;  // null: no ground truth (a real vehicle)
  MissionListener* listener = nullptr;    // null: nobody listens
};

}  // namespace predrecon::client
