// The mission loop's state and steps (FlyMission, client/mission.h), shared
// by the files that implement its parts:
//   mission.cc             set-up, the loop, flight, sensing, capture, triggers
//   mission_prediction.cc  the surface prediction client (M_P, change detection)
//   mission_planning.cc    the planning cycle (request, response, outages)
//   mission_resume.cc      going on with an interrupted mission
//   mission_report.cc      the outputs: trajectory.csv, collisions.csv, report.json,
//                          the timeline, the pictures
// The motion primitives (take-off, orbit) are free functions (motion.h).
// Internal to predrecon_client.
#pragma once

#include <chrono>
#include <fstream>
#include <map>
#include <memory>
#include <optional>
#include <string>
#include <vector>

#include "absl/container/flat_hash_set.h"
#include "absl/status/status.h"
#include "absl/status/statusor.h"
#include "client/dataset.h"
#include "client/mission.h"
#include "client/report.h"
#include "client/trajectory_follower.h"
#include "client/vehicle.h"
#include "core/camera.h"
#include "core/depth_integrator.h"
#include "core/recorded_mission.h"
#include "core/reference.h"
#include "core/voxel_map.h"

namespace predrecon::client::internal {

using Clock = std::chrono::steady_clock;

inline double MsSince(Clock::time_point t0) {
  return std::chrono::duration<double, std::milli>(Clock::now() - t0).count();
}

// The 0.5 m cells of a prediction, and the share of a cloud's points with no
// point of `cells` in their cell or a neighbouring one: how much a new
// prediction differs from the one the current plan used.
absl::flat_hash_set<int64_t> PredictionCells(const PointCloud3f& cloud);
double UnmatchedShare(const PointCloud3f& cloud, const absl::flat_hash_set<int64_t>& cells);

class Mission {
 public:
  Mission(const MissionPlatform& platform, MissionOptions options, MissionServices* services);

  absl::StatusOr<MissionResult> Run();

 private:
  enum class RefKind { kTakeoff, kTrajectory, kHover };
  enum class SpmState { kUnknown, kActive, kRetry, kOff };
  struct TimelineRow {
    double time_s, path_m, coverage;
    int64_t images;
  };

  double now() const { return clock_->now_s(); }
  double coverage() const { return evaluator_ != nullptr ? evaluator_->coverage() : 0.0; }
  void Log(const std::string& line);

  // mission.cc
  absl::Status Setup();
  absl::Status OpenLogs(const std::string& trajectory, const std::string& collisions);
  void RemoveStaleOutputs();
  absl::Status TakeOff();
  void SetReference(Reference reference, RefKind kind);
  double Follow(TrajectoryReference trajectory);
  absl::Status FlyPlan();
  absl::Status PlanStep();
  absl::Status Advance(double duration_s);
  absl::Status Step(double dt);
  absl::Status Sense();
  absl::Status Depth();
  void CheckAhead();
  absl::Status Capture(const Pose4& pose);
  void Progress();
  absl::Status Loop();
  std::string BudgetExhausted() const;
  std::string ReplanTrigger() const;
  bool SpmWanted() const { return spm_state_ != SpmState::kOff; }
  void Hover(double seconds);
  absl::Status FlyWhileComputing(double compute_ms, double model_latency_s);
  std::string MethodName() const;

  // mission_prediction.cc
  absl::Status Predict();
  absl::Status Accept(PointCloud3f cloud);
  absl::Status UseMapAsPrior(PointCloud3f surface);

  // mission_planning.cc
  absl::Status Cycle();
  absl::Status PlannerOutage(int cycle, const absl::Status& status);
  void Failed(int cycle, const std::string& why);

  // mission_resume.cc
  absl::Status Resume();

  // mission_report.cc
  absl::Status Finish();
  absl::Status WriteTimeline();
  void WriteGivenUp(JsonWriter* j) const;
  absl::Status WriteReport(double wall_s);

  static constexpr char kTrajectoryHeader[] = "time_s,x_m,y_m,z_m,yaw_rad,vx_mps,vy_mps,vz_mps,cycle,phase\n";
  static constexpr char kCollisionsHeader[] = "time_s,x_m,y_m,z_m,with\n";

  // Inputs.
  MissionPlatform platform_;
  Vehicle* vehicle_;
  MissionClock* clock_;
  MissionEvaluator* evaluator_;  // null: no ground truth
  MissionOptions o_;
  MissionServices* services_;
  v1::MissionConfig config_;
  PinholeCamera capture_camera_;
  double capture_pitch_ = 0.0;
  VehicleLimits limits_;

  // The map and the flight.
  std::unique_ptr<VoxelMap> map_;
  std::unique_ptr<DepthIntegrator> integrator_;
  Eigen::Vector3d last_position_ = Eigen::Vector3d::Zero();
  Eigen::Vector3d acceleration_ = Eigen::Vector3d::Zero();
  double path_length_ = 0.0;
  int64_t depth_frames_ = 0;

  // What the vehicle tracks.
  Reference ref_;
  RefKind ref_kind_ = RefKind::kTakeoff;
  double ref_end_s_ = 0.0;
  Eigen::Vector3d ref_goal_ = Eigen::Vector3d::Zero();
  double hover_until_s_ = 0.0;

  // Schedules (mission time).
  double next_row_s_ = 0.0, next_progress_s_ = 0.0, next_predict_s_ = 0.0;
  double next_timeline_s_ = 0.0;
  std::vector<TimelineRow> timeline_;
  double last_cycle_s_ = 0.0;

  // Prediction.
  SpmState spm_state_ = SpmState::kUnknown;
  bool have_prediction_ = false;
  bool prediction_changed_ = false;
  PointCloud3f prediction_cloud_;
  absl::flat_hash_set<int64_t> plan_prediction_cells_;
  v1::PredictRequest last_predict_request_;
  v1::PredictResponse last_prediction_;
  int predictions_ = 0, predictions_written_ = 0;
  int64_t spm_errors_ = 0;

  // Planning.
  int cycles_ = 0;
  // The planner's mission state (planner.proto MissionState): what the last
  // response returned, sent back unchanged with the next request.
  v1::MissionState mission_state_;
  double best_uncovered_ = -1.0, best_covered_ = 0.0, last_progress_s_ = 0.0;
  int64_t safety_stops_ = 0;
  int64_t failed_cycles_ = 0, failed_in_row_ = 0, no_path_cycles_ = 0, approximate_cycles_ = 0;
  // Planner outages (MissionOptions::planner_outage_s): when the current one
  // began (wall clock), its retries, and the totals.
  std::optional<Clock::time_point> outage_start_;
  int outage_retries_ = 0;
  int64_t outages_ = 0;
  double outage_total_s_ = 0.0;
  std::string outage_error_;
  int64_t coverage_cycles_ = 0, exploration_cycles_ = 0;
  std::string last_failure_, last_message_;
  v1::Vec3 last_global_direction_;
  std::map<std::string, int64_t> triggers_;
  std::map<std::string, int64_t> map_cache_;  // plans by PlannerTimings.map_cache
  bool complete_ = false;
  bool stop_ = false;  // the mission ends without completing (an offline plan's safety stop)
  std::string stop_reason_;
  double planned_length_m_ = 0.0;
  int64_t last_snapshot_bytes_ = 0;
  // The snapshot the planner answered last (what a delta is based on) and
  // the map's change mark when it was taken; none: send the whole map.
  std::optional<SnapshotKey> planner_has_;
  uint64_t planner_has_mark_ = 0;
  int64_t snapshot_deltas_sent_ = 0, snapshot_delta_misses_ = 0;
  double compute_in_flight_s_ = 0.0;

  // Capture and outputs.
  CapturePolicy capture_policy_;
  std::unique_ptr<DatasetWriter> dataset_;
  std::unique_ptr<RecordedMissionWriter> recorder_;
  std::ofstream trajectory_csv_, collisions_csv_;
  std::vector<Contact> collisions_;  // this mission's, before a resume too (collisions.csv)
  int64_t resumes_ = 0;              // times this mission was resumed (MissionOptions::resume)
  bool resume_pending_ = false;      // resumed: the first plan is due
  std::vector<Eigen::Vector3d> path_points_, capture_points_;
  LatencyStats stats_;
  Clock::time_point wall_start_;
  std::string load_start_;
  double pictures_ms_ = 0.0;
  MissionResult result_;
};

}  // namespace predrecon::client::internal
