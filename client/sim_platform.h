// The simulator as a mission platform (client/vehicle.h): the UAV model is the
// vehicle and its clock, the renderer the depth and capture cameras, and the
// ground truth the evaluator (coverage of the true surface, pictures of the
// true mesh). RunMission flies a mission in a scene with them; predrecon-fly
// and the benchmarks call it. The only part of the flight client that knows
// the simulator.
//
// Frames and units: world W (z up, metres, yaw about +z), simulated seconds.
// Thread-safety: one mission per platform, on one thread.
#pragma once

#include <memory>
#include <optional>
#include <vector>

#include "absl/status/statusor.h"
#include "client/mission.h"
#include "client/offline_plan.h"
#include "client/report.h"
#include "client/vehicle.h"
#include "core/camera.h"
#include "eval/coverage.h"
#include "eval/options.h"
#include "sim/renderer.h"
#include "sim/scene.h"
#include "sim/uav.h"

namespace predrecon::client {

class MissionServices;

// The simulated drone: vehicle, clock, depth camera and capture camera.
class SimVehicle : public Vehicle, public MissionClock, public DepthSource, public CaptureCamera {
 public:
  struct Options {
    VehicleLimits limits;
    // The depth camera (intrinsics, mounting pitch) and how often it takes a frame.
    PinholeCamera depth_camera;
    double depth_pitch_rad = 0.0;
    double depth_period_s = 0.4;
    // The capture camera.
    PinholeCamera capture_camera;
    double capture_pitch_rad = 0.0;
  };
  // The vehicle a mission with `options` flies: `flown` its config as flown
  // (MissionConfigAsFlown).
  static Options OptionsFor(const v1::MissionConfig& flown, const MissionOptions& options);

  // `world` (borrowed) renders the scene and checks collisions; the drone
  // starts at rest at `start`, at time 0. Errors: those of sim::Uav::Create.
  static absl::StatusOr<std::unique_ptr<SimVehicle>> Create(const sim::Renderer* world, const Options& options,
                                                            const Pose4& start);

  // Vehicle
  VehicleState state() const override;
  VehicleLimits limits() const override { return o_.limits; }
  void Track(Reference reference) override { reference_ = std::move(reference); }
  std::vector<Contact> TakeContacts() override;
  absl::Status Restore(const VehicleState& last) override;
  // MissionClock: steps the UAV towards the reference read at the step's end.
  double now_s() const override { return uav_->time_s(); }
  absl::Status Advance(double dt_s) override;
  // DepthSource: a frame rendered at the drone's pose when one is due
  // (every depth_period_s, the first at once).
  absl::StatusOr<std::vector<DepthFrame>> TakeFrames() override;
  // CaptureCamera: an image rendered at `pose`.
  absl::StatusOr<std::optional<ColorImage>> Take(const Pose4& pose, bool pixels) override;

  const sim::Uav& uav() const { return *uav_; }

 private:
  SimVehicle(const sim::Renderer* world, const Options& options) : world_(world), o_(options) {}
  absl::Status Place(const sim::UavState& state);

  const sim::Renderer* world_;
  Options o_;
  std::unique_ptr<sim::Uav> uav_;
  Reference reference_;
  int reported_contacts_ = 0;
  double next_depth_s_ = 0.0;
};

// Coverage of the scene's true surface by the captured images, and the
// pictures of the flight over the true mesh.
class SimEvaluator : public MissionEvaluator {
 public:
  // `world` and `scene` (borrowed) outlive the evaluator. Errors: those of
  // eval::CoverageEvaluator::Create.
  static absl::StatusOr<std::unique_ptr<SimEvaluator>> Create(const sim::Renderer* world, const sim::Scene& scene,
                                                              const PinholeCamera& capture_camera,
                                                              const eval::CoverageOptions& coverage,
                                                              const eval::PictureOptions& pictures);

  void AddView(const Eigen::Isometry3d& T_W_C) override { coverage_.AddView(T_W_C); }
  double coverage() const override { return coverage_.coverage(); }
  void Report(double min_viewable_normal_z, JsonWriter* json) const override;
  absl::Status WritePictures(const std::vector<Eigen::Vector3d>& path_m, const std::vector<Eigen::Vector3d>& captures_m,
                             const std::string& caption, const std::string& folder) override;

  const eval::CoverageEvaluator& evaluator() const { return coverage_; }

 private:
  SimEvaluator(const sim::Renderer* world, const sim::Scene& scene, eval::CoverageEvaluator coverage,
               const eval::PictureOptions& pictures)
      : world_(world), scene_(scene), coverage_(std::move(coverage)), pictures_(pictures) {}

  const sim::Renderer* world_;
  const sim::Scene& scene_;
  eval::CoverageEvaluator coverage_;
  eval::PictureOptions pictures_;
};

// `base` with the scene's target bounds and flight bounds around them: the
// target bounds grown by margin_xy_m horizontally and up to margin_z_m above
// the top, from the ground.
v1::MissionConfig MissionConfigForScene(const sim::Scene& scene, v1::MissionConfig base, double margin_xy_m = 8.0,
                                        double margin_z_m = 4.0);

// The offline plan for `scene`'s building with full knowledge of its true
// mesh (PlanOfflineForSurface over samples of it). `config` as the mission
// will fly it (MissionConfigForScene and any --config).
absl::StatusOr<v1::CoveragePlan> PlanOfflineForScene(const sim::Scene& scene, const v1::MissionConfig& config,
                                                     const OfflineFlightOptions& options);

// Flies one mission in `scene` with `services`: the simulated drone starts on
// the ground at options.start_pose, or MissionStartPose's default, and the
// ground truth evaluates it. Errors as FlyMission.
absl::StatusOr<MissionResult> RunMission(const sim::Scene& scene, const MissionOptions& options,
                                         MissionServices* services);

}  // namespace predrecon::client
