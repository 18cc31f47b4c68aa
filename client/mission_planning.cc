// The mission's planning cycle: the PlanRequest from the map, the prediction
// and the drone's state; the answer flown, failed or waited out; the record.
#include "client/internal/mission_loop.h"

#include <cmath>
#include <cstdlib>
#include <thread>

#include "absl/strings/str_cat.h"
#include "absl/strings/str_format.h"
#include "client/services.h"
#include "core/proto_convert.h"
#include "core/snapshot_codec.h"
#include "core/status_macros.h"

namespace predrecon::client::internal {
namespace {

// The report's name of a plan's MapCacheOutcome.
const char* MapCacheName(v1::MapCacheOutcome outcome) {
  switch (outcome) {
    case v1::MAP_CACHE_MISS: return "miss";
    case v1::MAP_CACHE_UPDATED: return "updated";
    case v1::MAP_CACHE_REUSED: return "reused";
    case v1::MAP_CACHE_OFF: return "off";
    default: return "unknown";
  }
}

const char* PlanStatusName(v1::PlanStatus s) {
  switch (s) {
    case v1::PLAN_STATUS_OK: return "OK";
    case v1::PLAN_STATUS_APPROXIMATE: return "APPROXIMATE";
    case v1::PLAN_STATUS_COMPLETE: return "COMPLETE";
    case v1::PLAN_STATUS_NO_PATH: return "NO_PATH";
    default: return "UNSPECIFIED";
  }
}

bool HasTrajectory(const v1::Trajectory& t) { return t.sample_yaws_rad_size() > 0 || t.control_points_m_size() > 0; }

}  // namespace


absl::Status Mission::Cycle() {
  resume_pending_ = false;
  const int cycle = cycles_++;
  const double request_time = now();
  const Pose4 pose = vehicle_->state().pose();
  v1::PlanRequest request;
  request.set_drone_id(o_.drone_id);
  request.set_request_id(absl::StrCat("cycle-", cycle));
  const auto t0 = Clock::now();
  // The map: the blocks changed since the snapshot the planner answered
  // last, or the whole map.
  const bool delta = o_.snapshot_deltas && planner_has_.has_value();
  uint64_t mark = 0;
  SnapshotContent content = map_->ChangedBlocksContent(delta ? planner_has_mark_ : 0, &mark);
  if (delta) content.base = planner_has_;
  auto snapshot = EncodeSnapshot(content);
  if (!snapshot.ok()) return snapshot.status();
  double encode_ms = MsSince(t0);
  stats_.Add(delta ? "snapshot_encode_delta" : "snapshot_encode_full", encode_ms);
  stats_.Add("snapshot_encode", encode_ms);
  last_snapshot_bytes_ = static_cast<int64_t>(snapshot->ByteSizeLong());
  if (delta) ++snapshot_deltas_sent_;
  *request.mutable_map() = std::move(*snapshot);
  const bool coverage_mode = have_prediction_;
  if (coverage_mode) *request.mutable_predicted_surface() = last_prediction_.predicted_surface();
  *request.mutable_pose() = ToProto(pose);
  ToProto(vehicle_->state().velocity_mps, request.mutable_velocity_mps());
  ToProto(acceleration_, request.mutable_acceleration_mps2());
  *request.mutable_last_global_direction() = last_global_direction_;
  *request.mutable_config() = config_;
  *request.mutable_params() = o_.planner_params;
  request.set_mode(coverage_mode ? v1::PLAN_MODE_COVERAGE : v1::PLAN_MODE_EXPLORATION);
  request.set_time_s(request_time);
  *request.mutable_state() = mission_state_;  // as the last response returned it
  ++(coverage_mode ? coverage_cycles_ : exploration_cycles_);

  const auto t1 = Clock::now();
  absl::StatusOr<v1::PlanResponse> response = services_->Plan(request, absl::Milliseconds(1000.0 * o_.plan_timeout_s));
  if (delta && !response.ok() && response.status().code() == absl::StatusCode::kFailedPrecondition) {
    // The planner lacks the delta's base (restarted, another replica, its
    // cache evicted): the whole map, at once.
    ++snapshot_delta_misses_;
    const auto t2 = Clock::now();
    auto full = EncodeSnapshot(map_->ChangedBlocksContent(0, &mark));
    if (!full.ok()) return full.status();
    const double full_ms = MsSince(t2);
    encode_ms += full_ms;
    stats_.Add("snapshot_encode_full", full_ms);
    last_snapshot_bytes_ = static_cast<int64_t>(full->ByteSizeLong());
    *request.mutable_map() = std::move(*full);
    response = services_->Plan(request, absl::Milliseconds(1000.0 * o_.plan_timeout_s));
  }
  const double plan_ms = MsSince(t1);
  if (response.ok()) {
    planner_has_ = KeyOf(request.map());
    planner_has_mark_ = mark;
  }
  stats_.Add("plan_rpc", plan_ms);
  RETURN_IF_ERROR(FlyWhileComputing(encode_ms + plan_ms, o_.plan_latency_s));
  last_cycle_s_ = now();

  if (o_.log_cycles) {
    if (response.ok()) {
      const v1::Trajectory& tr = response->trajectory();
      std::string goal = "none";
      if (response->local_path_size() > 0) {
        const v1::Pose& g = response->local_path(response->local_path_size() - 1).pose();
        goal = absl::StrFormat("(%.2f, %.2f, %.2f, yaw %.2f)", g.position_m().x(), g.position_m().y(),
                               g.position_m().z(), g.yaw_rad());
      }
      Log(absl::StrFormat("cycle %d at t %.1f s from (%.2f, %.2f, %.2f, yaw %.2f): %s in %.0f ms, trajectory %.1f s "
                          "(%d samples) to %s via %d local waypoints, uncovered %u predicted + %u observed: %s",
                          cycle, request_time, pose.position_m.x(), pose.position_m.y(), pose.position_m.z(),
                          pose.yaw_rad, PlanStatusName(response->status()), plan_ms, tr.duration_s(),
                          tr.sample_yaws_rad_size(), goal, response->local_path_size(),
                          response->uncovered().predicted_points(), response->uncovered().observed_points(),
                          response->message()));
    } else {
      Log(absl::StrFormat("cycle %d at t %.1f s: %s in %.0f ms", cycle, request_time, response.status().ToString(),
                          plan_ms));
    }
  }
  absl::Status fatal;
  if (!response.ok()) {
    const absl::StatusCode code = response.status().code();
    // No planner behind the address, or not allowed to use it: replanning cannot help. Anything else
    // (deadline, unavailable, a planner's internal error, even INVALID_ARGUMENT about its own
    // intermediate results) is one failed cycle; max_failed_cycles in a row end the mission.
    if (code == absl::StatusCode::kUnimplemented || code == absl::StatusCode::kPermissionDenied ||
        code == absl::StatusCode::kUnauthenticated) {
      fatal = absl::Status(code, absl::StrCat("cycle ", cycle, ": ", response.status().message()));
    } else if (code == absl::StatusCode::kUnavailable || code == absl::StatusCode::kDeadlineExceeded ||
               code == absl::StatusCode::kResourceExhausted || code == absl::StatusCode::kCancelled) {
      // (The client never cancels its calls: CANCELLED is a server going down.)
      RETURN_IF_ERROR(PlannerOutage(cycle, response.status()));
    } else {
      Failed(cycle, absl::StrCat("call failed: ", response.status().ToString()));
    }
  } else {
    const v1::PlannerTimings& t = response->timings();
    stats_.Add("planner_validate", t.validate_ms());
    stats_.Add("planner_decode", t.decode_ms());
    stats_.Add("planner_map_sync", t.map_sync_ms());
    stats_.Add("planner_uncovered", t.uncovered_ms());
    stats_.Add("planner_internal_space", t.ghpr_ms());
    stats_.Add("planner_clustering", t.clustering_ms());
    stats_.Add("planner_viewpoints", t.viewpoints_ms());
    stats_.Add("planner_cost_matrix", t.cost_matrix_ms());
    stats_.Add("planner_atsp", t.atsp_ms());
    stats_.Add("planner_local", t.local_ms());
    stats_.Add("planner_trajectory", t.trajectory_ms());
    stats_.Add("planner_total", t.total_ms());
    ++map_cache_[MapCacheName(t.map_cache())];
    if (outage_start_) {
      const double lasted_s = MsSince(*outage_start_) / 1000.0;
      outage_total_s_ += lasted_s;
      Log(absl::StrFormat("cycle %d: the planner answers again after %.1f s of wall time and %d retries", cycle,
                          lasted_s, outage_retries_));
      outage_start_.reset();
    }
    last_message_ = response->message();
    mission_state_ = response->state();
    // Progress: less left to cover, or more of the map covered (in
    // exploration the uncovered count grows with the map at first).
    const double uncovered = response->uncovered().total_points();
    const double covered = response->uncovered().covered_surface_voxels();
    if (best_uncovered_ < 0 || uncovered < 0.98 * best_uncovered_ || covered > 1.005 * best_covered_ + 10) {
      last_progress_s_ = now();
    }
    best_uncovered_ = best_uncovered_ < 0 ? uncovered : std::min(best_uncovered_, uncovered);
    best_covered_ = std::max(best_covered_, covered);
    if (response->complete() || response->status() == v1::PLAN_STATUS_COMPLETE) {
      complete_ = true;
      stop_reason_ = absl::StrCat("the planner reports complete (", response->message(), ")");
      Log(absl::StrCat("cycle ", cycle, ": ", stop_reason_));
    } else if ((response->status() == v1::PLAN_STATUS_OK || response->status() == v1::PLAN_STATUS_APPROXIMATE) &&
               HasTrajectory(response->trajectory())) {
      auto trajectory = TrajectoryReference::Create(response->trajectory());
      if (!trajectory.ok()) {
        Failed(cycle, absl::StrCat("unusable trajectory: ", trajectory.status().message()));
      } else {
        Follow(std::move(*trajectory));
        if (failed_in_row_ > 0) {
          Log(absl::StrCat("cycle ", cycle, ": a trajectory again after ", failed_in_row_, " failed cycle(s)"));
        }
        failed_in_row_ = 0;
        last_global_direction_ = response->global_direction();
        if (have_prediction_) plan_prediction_cells_ = PredictionCells(prediction_cloud_);
        prediction_changed_ = false;
        if (response->approximate()) ++approximate_cycles_;
      }
    } else {
      if (response->status() == v1::PLAN_STATUS_NO_PATH) ++no_path_cycles_;
      Failed(cycle, absl::StrCat(PlanStatusName(response->status()), ": ", response->message()));
    }
  }
  if (platform_.listener != nullptr) platform_.listener->OnCycle(*map_, response.ok() ? &*response : nullptr);
  if (recorder_) {
    v1::RecordedPlanningCycle record;
    record.set_cycle(cycle);
    record.set_time_s(request_time);
    *record.mutable_true_pose() = ToProto(pose);
    if (coverage_mode) {
      *record.mutable_predict_request() = last_predict_request_;
      *record.mutable_predict_response() = last_prediction_;
    }
    *record.mutable_plan_request() = std::move(request);
    if (response.ok()) *record.mutable_plan_response() = *response;
    record.set_plan_latency_ms(plan_ms);
    RETURN_IF_ERROR(recorder_->Append(record));
  }
  return fatal;
}

// The planner could not be reached: hold the position and retry after a
// wait on the wall clock that doubles with every retry (or the server's
// "retry after N ms" hint, when longer). The drone hovers for as long in
// mission time.
absl::Status Mission::PlannerOutage(int cycle, const absl::Status& status) {
  if (!outage_start_) {
    outage_start_ = Clock::now();
    outage_retries_ = 0;
    ++outages_;
    Log(absl::StrFormat("cycle %d: the planner cannot be reached (%s): holding position, retrying with backoff for "
                        "up to %.0f s",
                        cycle, status.ToString(), o_.planner_outage_s));
  }
  outage_error_ = status.ToString();
  double wait_s = std::min(o_.planner_retry_max_s, o_.planner_retry_initial_s * std::pow(2.0, outage_retries_));
  const std::string message(status.message());
  if (const std::size_t at = message.find("retry after "); at != std::string::npos) {
    wait_s = std::max(wait_s, std::atof(message.c_str() + at + 12) / 1000.0);
  }
  ++outage_retries_;
  Hover(wait_s);
  std::this_thread::sleep_for(std::chrono::microseconds(static_cast<int64_t>(wait_s * 1e6)));
  return absl::OkStatus();
}

// No trajectory this cycle: hover where the drone is and replan soon.
void Mission::Failed(int cycle, const std::string& why) {
  ++failed_cycles_;
  ++failed_in_row_;
  last_failure_ = why;
  if (failed_in_row_ == 1 || failed_in_row_ % 5 == 0) {
    Log(absl::StrFormat("cycle %d: no trajectory (%s); hovering %.1f s and replanning%s", cycle, why,
                        o_.hover_before_replan_s,
                        failed_in_row_ > 1 ? absl::StrCat(" [", failed_in_row_, " in a row]") : ""));
  }
  Hover(o_.hover_before_replan_s);
}

}  // namespace predrecon::client::internal
