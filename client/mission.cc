// The mission loop: sense, predict, plan, fly, capture; then the report
// (mission_report.cc). The loop's parts: client/internal/mission_loop.h.
#include "client/mission.h"

#include <algorithm>
#include <cmath>
#include <filesystem>
#include <iostream>
#include <memory>

#include "absl/strings/str_cat.h"
#include "absl/strings/str_format.h"
#include "absl/time/clock.h"
#include "client/internal/mission_loop.h"
#include "client/motion.h"
#include "client/safety_monitor.h"
#include "client/services.h"
#include "core/proto_convert.h"
#include "core/status_macros.h"
#include "core/validation.h"

namespace predrecon::client {
namespace internal {

std::string LoadAverage();  // mission_report.cc

Mission::Mission(const MissionPlatform& platform, MissionOptions options, MissionServices* services)
    : platform_(platform),
      vehicle_(platform.vehicle),
      clock_(platform.clock),
      evaluator_(platform.evaluator),
      o_(std::move(options)),
      services_(services),
      capture_policy_(o_.capture) {}

absl::StatusOr<MissionResult> Mission::Run() {
  wall_start_ = Clock::now();
  load_start_ = LoadAverage();
  RETURN_IF_ERROR(Setup());
  Log(absl::StrCat("scene ", platform_.world, ", planner ", services_->planner_endpoint(), ", spm ",
                   services_->spm_endpoint(), ", output ", o_.out_dir));
  absl::Status flown = o_.plan ? FlyPlan() : o_.resume ? Resume() : TakeOff();
  if (flown.ok()) flown = Loop();
  if (!flown.ok()) stop_reason_ = absl::StrCat("error: ", flown.message());
  absl::Status written = Finish();
  if (!flown.ok()) return flown;
  if (!written.ok()) return written;
  return result_;
}

void Mission::Log(const std::string& line) {
  const std::string text = absl::StrCat("[fly] ", line);
  if (o_.log) {
    o_.log(text);
  } else {
    std::cout << text << std::endl;
  }
}

absl::Status Mission::Setup() {
  RETURN_IF_ERROR(o_.Validate());
  RETURN_IF_ERROR(ValidateMissionConfig(o_.config, "config"));
  if (vehicle_ == nullptr || clock_ == nullptr || platform_.depth == nullptr || platform_.camera == nullptr) {
    return absl::InvalidArgumentError("platform: needs a vehicle, a clock, a depth source and a capture camera");
  }
  std::error_code ec;
  std::filesystem::create_directories(o_.out_dir, ec);
  if (ec) return absl::UnavailableError(absl::StrCat("cannot create ", o_.out_dir, ": ", ec.message()));
  if (!o_.resume) RemoveStaleOutputs();

  config_ = MissionConfigAsFlown(o_);
  capture_camera_ = CaptureCameraModel(config_);
  capture_pitch_ = config_.capture_camera().pitch_rad();
  limits_ = vehicle_->limits();

  VoxelMapOptions map_options;
  map_options.resolution_m = o_.map_resolution_m;
  map_options.bounds_m = MissionMapBounds(config_, o_.map_margin_m);
  auto map = VoxelMap::Create(map_options);
  if (!map.ok()) return map.status();
  map_ = std::make_unique<VoxelMap>(std::move(*map));
  DepthIntegratorOptions integrator_options;
  integrator_options.pixel_stride = o_.depth_pixel_stride;
  integrator_ = std::make_unique<DepthIntegrator>(integrator_options);

  // The start: where the vehicle is (on the ground, in front of the building).
  const Eigen::Vector3d start = vehicle_->state().position_m;
  if (!map_->InMap(start)) {
    return absl::InvalidArgumentError(absl::StrCat("start position (", start.x(), ", ", start.y(), ", ", start.z(),
                                                   ") is outside the flight bounds"));
  }
  last_position_ = start;
  if (o_.resume) return absl::OkStatus();  // the rest comes from what the interrupted run wrote (Resume)
  auto dataset = DatasetWriter::Create(o_.out_dir, capture_camera_, capture_pitch_, o_.capture.write_images);
  if (!dataset.ok()) return dataset.status();
  dataset_ = std::make_unique<DatasetWriter>(std::move(*dataset));

  if (o_.record) {
    v1::RecordedMissionHeader header;
    header.set_format_version(1);
    header.set_drone_id(o_.drone_id);
    header.set_scene(platform_.world);
    header.set_method(absl::StrCat(MethodName(), ": hierarchical (planner ", services_->planner_endpoint(), ")"));
    header.set_created_unix_ms(absl::ToUnixMillis(absl::Now()));
    header.set_writer("predrecon-fly 0.1.0");
    *header.mutable_config() = config_;
    auto writer = RecordedMissionWriter::Create(o_.out_dir + "/mission.prmission", header);
    if (!writer.ok()) return writer.status();
    recorder_ = std::move(*writer);
  }
  return OpenLogs(kTrajectoryHeader, "");
}

absl::Status Mission::TakeOff() {
  TakeOffSequence takeoff =
      TakeOffPoses(config_, limits_, vehicle_->state().pose(), now(), o_.takeoff_height_m, o_.initial_look_rad);
  std::vector<TimedPose>& poses = takeoff.poses;
  const double h = takeoff.height_m;
  Log(absl::StrFormat("take-off to %.1f m and a %.0f deg look at the building", h, o_.initial_look_rad * 180 / M_PI));
  Eigen::Vector3d goal = poses.back().pose.position_m;
  if (o_.orbit_first) {
    std::string orbit;
    goal = AppendOrbit(config_, o_.orbit, limits_, &poses, &orbit);
    Log(orbit);
  }
  const double t = poses.back().time_s;
  auto reference = MakeReference(std::move(poses));
  if (!reference.ok()) return reference.status();
  SetReference(std::move(*reference), RefKind::kTakeoff);
  ref_end_s_ = t + 0.5;
  ref_goal_ = goal;
  RETURN_IF_ERROR(Sense());  // the first frame, on the ground
  return Advance(ref_end_s_ - now());
}

// What the vehicle tracks from now on.
void Mission::SetReference(Reference reference, RefKind kind) {
  ref_ = std::move(reference);
  ref_kind_ = kind;
  vehicle_->Track(ref_);
}

// The trajectory becomes the reference from now on; returns its length.
double Mission::Follow(TrajectoryReference trajectory) {
  auto shared = std::make_shared<TrajectoryReference>(std::move(trajectory));
  SetReference([shared](double t) { return shared->At(t); }, RefKind::kTrajectory);
  ref_end_s_ = shared->end_time_s();
  ref_goal_ = shared->final_position_m();
  planned_length_m_ += shared->length_m();
  return shared->length_m();
}

// An offline plan (MissionOptions::plan): its trajectory from now on, no planning.
absl::Status Mission::FlyPlan() {
  spm_state_ = SpmState::kOff;
  v1::Trajectory t = *o_.plan;
  t.set_start_time_s(now());
  auto trajectory = TrajectoryReference::Create(t);
  if (!trajectory.ok()) return trajectory.status();
  const double length_m = Follow(std::move(*trajectory));
  Log(absl::StrFormat("flying the offline plan: %.1f m, %.0f s", length_m, t.duration_s()));
  return Sense();  // the first frame, on the ground
}

// The plan flown to its end, or stopped by the safety monitor; else one step.
absl::Status Mission::PlanStep() {
  if (ref_kind_ == RefKind::kHover) {
    stop_reason_ = "safety stop on the offline plan (it is not safe in this world)";
    stop_ = true;
    return absl::OkStatus();
  }
  if (now() >= ref_end_s_ + 0.5) {
    complete_ = true;
    stop_reason_ = "the offline plan is flown";
    return absl::OkStatus();
  }
  return Step(o_.sim_step_s);
}

absl::Status Mission::Advance(double duration_s) {
  const double end = now() + duration_s;
  while (now() < end - 1e-9) {
    const double dt = std::min(o_.sim_step_s, end - now());
    if (dt < 1e-6) break;
    RETURN_IF_ERROR(Step(dt));
  }
  return absl::OkStatus();
}

absl::Status Mission::Step(double dt) {
  const Eigen::Vector3d v_before = vehicle_->state().velocity_mps;
  RETURN_IF_ERROR(clock_->Advance(dt));
  const VehicleState s = vehicle_->state();
  acceleration_ = (s.velocity_mps - v_before) / dt;
  path_length_ += (s.position_m - last_position_).norm();
  last_position_ = s.position_m;
  for (const Contact& c : vehicle_->TakeContacts()) {
    collisions_.push_back(c);
    collisions_csv_ << absl::StrFormat("%.3f,%.4f,%.4f,%.4f,%s\n", c.time_s, c.position_m.x(), c.position_m.y(),
                                       c.position_m.z(), c.is_ground ? "ground" : "building");
    collisions_csv_.flush();
    Log(absl::StrFormat("collision at t %.2f s at (%.2f, %.2f, %.2f) with the %s", c.time_s, c.position_m.x(),
                        c.position_m.y(), c.position_m.z(), c.is_ground ? "ground" : "building"));
  }
  return Sense();
}

absl::Status Mission::Sense() {
  const Pose4 pose = vehicle_->state().pose();
  RETURN_IF_ERROR(Depth());
  if (capture_policy_.ShouldCapture(now(), pose)) RETURN_IF_ERROR(Capture(pose));
  if (now() >= next_row_s_ - 1e-9) {
    const VehicleState s = vehicle_->state();
    const char* phase = ref_kind_ == RefKind::kTakeoff ? "takeoff" : ref_kind_ == RefKind::kHover ? "hover" : "plan";
    trajectory_csv_ << absl::StrFormat("%.3f,%.4f,%.4f,%.4f,%.5f,%.4f,%.4f,%.4f,%d,%s\n", now(), s.position_m.x(),
                                       s.position_m.y(), s.position_m.z(), s.yaw_rad, s.velocity_mps.x(),
                                       s.velocity_mps.y(), s.velocity_mps.z(), cycles_, phase);
    trajectory_csv_.flush();  // a crash loses no row (predrecon-fly --resume reads them)
    path_points_.push_back(s.position_m);
    next_row_s_ = std::max(next_row_s_ + o_.trajectory_period_s, now() + 0.5 * o_.trajectory_period_s);
  }
  if (now() >= next_timeline_s_ - 1e-9) {
    timeline_.push_back({now(), path_length_, coverage(), static_cast<int64_t>(dataset_->images().size())});
    next_timeline_s_ = std::max(next_timeline_s_ + o_.timeline_period_s, now() + 0.5 * o_.timeline_period_s);
  }
  if (o_.progress_period_s > 0 && now() >= next_progress_s_ - 1e-9) {
    Progress();
    next_progress_s_ = std::max(next_progress_s_ + o_.progress_period_s, now() + 0.5 * o_.progress_period_s);
  }
  return absl::OkStatus();
}

// The depth frames taken since the last step into the map; after each, the
// safety monitor.
absl::Status Mission::Depth() {
  auto t0 = Clock::now();
  absl::StatusOr<std::vector<DepthFrame>> frames = platform_.depth->TakeFrames();
  if (!frames.ok()) return frames.status();
  if (frames->empty()) return absl::OkStatus();
  stats_.Add("depth_render", MsSince(t0));
  for (const DepthFrame& frame : *frames) {
    t0 = Clock::now();
    RETURN_IF_ERROR(integrator_->Integrate(frame, map_.get()));
    stats_.Add("integrate", MsSince(t0));
    ++depth_frames_;
    if (ref_kind_ == RefKind::kTrajectory && o_.safety.horizon_s > 0) CheckAhead();
  }
  return absl::OkStatus();
}

// The safety monitor: the next seconds of the trajectory against the map
// as it is now. When they are no longer safe, brake within the limits, hold
// where the drone comes to rest and replan from there.
void Mission::CheckAhead() {
  const double from = now();
  const double to = std::min(ref_end_s_, from + o_.safety.horizon_s);
  const Reference& ref = ref_;
  const std::optional<Hazard> hazard =
      FirstHazard(*map_, [&ref](double t) { return ref(t).position_m; }, from, to, o_.safety);
  if (!hazard) return;
  ++safety_stops_;
  const VehicleState s = vehicle_->state();
  Eigen::Vector3d hold = StoppingPoint(s.position_m, s.velocity_mps, limits_.a_max_mps2);
  const auto at = [](const Eigen::Vector3d& p) { return [p](double) { return p; }; };
  if (FirstHazard(*map_, at(hold), 0.0, 0.0, o_.safety)) hold = s.position_m;
  const double yaw = s.yaw_rad;
  SetReference(HoldReference({hold, yaw}), RefKind::kHover);
  const double brake_s = s.velocity_mps.norm() / limits_.a_max_mps2;
  hover_until_s_ = now() + brake_s + 0.2;
  ref_goal_ = hold;
  Log(absl::StrFormat("safety stop at t %.1f s: the trajectory comes within %.2f m of the map's surface at "
                      "(%.2f, %.2f, %.2f) in %.1f s; braking, holding and replanning",
                      now(), (hazard->position_m - hazard->obstacle_m).norm(), hazard->obstacle_m.x(),
                      hazard->obstacle_m.y(), hazard->obstacle_m.z(), hazard->time_s - now()));
}

absl::Status Mission::Capture(const Pose4& pose) {
  const Eigen::Isometry3d T_W_C = CameraPoseInWorld(pose, capture_pitch_);
  std::optional<ColorImage> image;
  {
    const auto t0 = Clock::now();
    auto taken = platform_.camera->Take(pose, o_.capture.write_images);
    if (!taken.ok()) return taken.status();
    image = std::move(*taken);
    if (o_.capture.write_images) stats_.Add("capture_render", MsSince(t0));
  }
  auto t0 = Clock::now();
  auto added = dataset_->Add(now(), pose, image ? &*image : nullptr);
  if (!added.ok()) return added.status();
  if (o_.capture.write_images) stats_.Add("capture_write", MsSince(t0));
  if (evaluator_ != nullptr) {
    t0 = Clock::now();
    evaluator_->AddView(T_W_C);
    stats_.Add("coverage_update", MsSince(t0));
  }
  capture_policy_.Taken(now(), pose);
  capture_points_.push_back(pose.position_m);
  return absl::OkStatus();
}

void Mission::Progress() {
  const char* what = ref_kind_ == RefKind::kTakeoff ? "take-off"
                     : ref_kind_ == RefKind::kHover ? "hovering"
                     : o_.plan                      ? "offline plan"
                     : have_prediction_             ? "covering"
                                                    : "exploring";
  const std::string covered =
      evaluator_ != nullptr ? absl::StrFormat(" | coverage %5.1f %%", 100.0 * coverage()) : std::string();
  Log(absl::StrFormat("t %6.1f s | path %6.1f m | images %4d%s | cycle %3d | %s | wall %.0f s", now(), path_length_,
                      static_cast<int>(dataset_->images().size()), covered, cycles_, what,
                      MsSince(wall_start_) / 1000.0));
}

absl::Status Mission::Loop() {
  while (!complete_ && !stop_) {
    if (std::string reason = BudgetExhausted(); !reason.empty()) {
      stop_reason_ = reason;
      return absl::OkStatus();
    }
    if (o_.plan) {
      RETURN_IF_ERROR(PlanStep());
      continue;
    }
    if (SpmWanted() && now() >= next_predict_s_ - 1e-9) {
      RETURN_IF_ERROR(Predict());
      continue;
    }
    if (std::string trigger = ReplanTrigger(); !trigger.empty()) {
      ++triggers_[trigger];
      RETURN_IF_ERROR(Cycle());
      continue;
    }
    RETURN_IF_ERROR(Step(o_.sim_step_s));
  }
  return absl::OkStatus();
}

std::string Mission::BudgetExhausted() const {
  if (now() >= o_.max_flight_time_s) {
    return absl::StrFormat("flight-time budget used up (%.0f s)", o_.max_flight_time_s);
  }
  if (o_.max_path_length_m > 0 && path_length_ >= o_.max_path_length_m) {
    return absl::StrFormat("path-length budget used up (%.0f m)", o_.max_path_length_m);
  }
  if (o_.max_wall_time_s > 0 && MsSince(wall_start_) / 1000.0 >= o_.max_wall_time_s) {
    return absl::StrFormat("wall-time budget used up (%.0f s)", o_.max_wall_time_s);
  }
  if (o_.max_cycles > 0 && cycles_ >= o_.max_cycles) return absl::StrCat("planning-cycle budget used up (", o_.max_cycles, ")");
  if (o_.max_stall_s > 0 && best_uncovered_ >= 0 && now() - last_progress_s_ >= o_.max_stall_s) {
    return absl::StrFormat(
        "no progress for %.0f s: the planner's uncovered surface did not shrink below %.0f points and its covered "
        "surface did not grow beyond %.0f voxels (+0.5 %%)",
        o_.max_stall_s, best_uncovered_, best_covered_);
  }
  if (outage_start_ && MsSince(*outage_start_) / 1000.0 >= o_.planner_outage_s) {
    return absl::StrFormat(
        "the planner could not be reached for %.0f s of wall time (%d retries; last: %s): the drone holds its "
        "position and the mission ends",
        MsSince(*outage_start_) / 1000.0, outage_retries_, outage_error_);
  }
  if (o_.max_failed_cycles > 0 && failed_in_row_ >= o_.max_failed_cycles) {
    return absl::StrCat(failed_in_row_, " planning cycles in a row without a trajectory (last: ", last_failure_, ")");
  }
  return "";
}

std::string Mission::ReplanTrigger() const {
  switch (ref_kind_) {
    case RefKind::kTakeoff:
      return now() >= ref_end_s_ - 1e-9 ? "initial" : "";
    case RefKind::kHover:
      if (resume_pending_) return "resume";
      return now() >= hover_until_s_ - 1e-9 ? "after_hover" : "";
    case RefKind::kTrajectory:
      if (prediction_changed_) return "prediction_changed";
      if (now() >= ref_end_s_ && (vehicle_->state().position_m - ref_goal_).norm() <= o_.goal_reached_m) {
        return "goal_reached";
      }
      if (now() >= ref_end_s_ + 2.0) return "goal_timeout";
      if (now() - last_cycle_s_ >= o_.replan_period_s - 1e-9) return "period";
      return "";
  }
  return "";
}

void Mission::Hover(double seconds) {
  const Pose4 here = vehicle_->state().pose();
  SetReference(HoldReference(here), RefKind::kHover);
  hover_until_s_ = now() + seconds;
  ref_goal_ = here.position_m;
}

// The drone flies on (its last trajectory, or hovering) while the client computes.
absl::Status Mission::FlyWhileComputing(double compute_ms, double model_latency_s) {
  const double s = o_.compute_time_scale > 0 ? o_.compute_time_scale * compute_ms / 1000.0 : model_latency_s;
  compute_in_flight_s_ += s;
  return Advance(s);
}

}  // namespace internal

absl::StatusOr<MissionResult> FlyMission(const MissionPlatform& platform, const MissionOptions& options,
                                         MissionServices* services) {
  if (services == nullptr) return absl::InvalidArgumentError("FlyMission: no services");
  internal::Mission mission(platform, options, services);
  return mission.Run();
}

}  // namespace predrecon::client
