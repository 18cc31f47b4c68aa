// Going on with a mission an interrupted run left in its output folder.
#include "client/internal/mission_loop.h"

#include <fstream>
#include <string>
#include <vector>

#include "absl/strings/numbers.h"
#include "absl/strings/str_cat.h"
#include "absl/strings/str_format.h"
#include "absl/strings/str_split.h"
#include "core/proto_convert.h"
#include "core/snapshot_codec.h"
#include "core/status_macros.h"

namespace predrecon::client::internal {


// Goes on with the mission an interrupted run (a crash, a kill) left in
// out_dir: its recording (the planner's mission state, the last map the
// planner got, the prediction), its manifest and images, trajectory.csv
// and collisions.csv, each up to its last whole record. The drone held its
// position when the client died (what an autopilot does when its offboard
// link goes quiet): it goes on from the last trajectory row, at rest, and
// plans at once. The depth frames after the last plan are not in the map
// any more; the drone sees that space again.
absl::Status Mission::Resume() {
  const std::string& dir = o_.out_dir;
  // The images: every manifest row whose image is there, once.
  auto rows = ReadManifest(dir + "/manifest.csv", /*drop_torn_tail=*/true);
  if (!rows.ok()) return absl::FailedPreconditionError(absl::StrCat("resume: ", rows.status().message()));
  auto dataset = DatasetWriter::Resume(dir, capture_camera_, capture_pitch_, o_.capture.write_images, *rows);
  if (!dataset.ok()) return absl::Status(dataset.status().code(), absl::StrCat("resume: ", dataset.status().message()));
  dataset_ = std::make_unique<DatasetWriter>(std::move(*dataset));

  // The flight so far: trajectory.csv (path, last pose, earlier resumes) and collisions.csv.
  std::string trajectory = kTrajectoryHeader, collisions;
  std::optional<VehicleState> last;
  std::vector<double> row_times;
  {
    std::ifstream in(dir + "/trajectory.csv");
    if (!in) return absl::FailedPreconditionError(absl::StrCat("resume: cannot read ", dir, "/trajectory.csv"));
    std::string line;
    for (int n = 1; std::getline(in, line); ++n) {
      if (in.eof()) break;  // no newline after it: cut short
      if (n == 1 || line.empty()) continue;
      std::vector<std::string> f = absl::StrSplit(line, ',');
      double v[8];
      bool ok = f.size() == 10;
      for (int k = 0; ok && k < 8; ++k) ok = absl::SimpleAtod(f[k], &v[k]);
      if (!ok) return absl::DataLossError(absl::StrCat("resume: ", dir, "/trajectory.csv:", n, ": not a row"));
      VehicleState row;
      row.time_s = v[0];
      row.position_m = {v[1], v[2], v[3]};
      row.yaw_rad = v[4];
      if (last) path_length_ += (row.position_m - last->position_m).norm();
      if (f[9] == "resume") ++resumes_;
      last = row;
      path_points_.push_back(row.position_m);
      row_times.push_back(row.time_s);
      absl::StrAppend(&trajectory, line, "\n");
    }
  }
  if (!last) return absl::FailedPreconditionError(absl::StrCat("resume: ", dir, "/trajectory.csv has no row"));
  {
    std::ifstream in(dir + "/collisions.csv");
    std::string line;
    for (int n = 1; in && std::getline(in, line); ++n) {
      if (in.eof()) break;
      absl::StrAppend(&collisions, line, "\n");
      if (n == 1 || line.empty()) continue;
      std::vector<std::string> f = absl::StrSplit(line, ',');
      Contact c;
      if (f.size() != 5 || !absl::SimpleAtod(f[0], &c.time_s) || !absl::SimpleAtod(f[1], &c.position_m.x()) ||
          !absl::SimpleAtod(f[2], &c.position_m.y()) || !absl::SimpleAtod(f[3], &c.position_m.z())) {
        return absl::DataLossError(absl::StrCat("resume: ", dir, "/collisions.csv:", n, ": not a row"));
      }
      c.is_ground = f[4] == "ground";
      collisions_.push_back(c);
    }
  }

  // The planning so far: the recording, up to its last whole cycle.
  std::vector<v1::RecordedPlanningCycle> cycles;
  if (o_.record) {
    v1::RecordedMissionHeader header;
    auto writer = RecordedMissionWriter::Resume(dir + "/mission.prmission", &header, &cycles);
    if (!writer.ok()) return absl::Status(writer.status().code(), absl::StrCat("resume: ", writer.status().message()));
    if (header.scene() != platform_.world || header.drone_id() != o_.drone_id) {
      return absl::InvalidArgumentError(absl::StrCat("resume: ", dir, " holds drone ", header.drone_id(), "'s mission on ",
                                                     header.scene(), ", not drone ", o_.drone_id, " on ", platform_.world));
    }
    if (header.config().SerializeAsString() != config_.SerializeAsString()) {
      return absl::InvalidArgumentError(absl::StrCat(
          "resume: the mission config differs from the one ", dir, " was flown with (give the same flags as then)"));
    }
    recorder_ = std::move(*writer);
  }
  SnapshotChain maps;  // the recorded snapshots, deltas among them, as whole maps
  SnapshotContent last_map;
  for (const v1::RecordedPlanningCycle& c : cycles) {
    auto whole = maps.Resolve(c.plan_request().map(), c.has_plan_response());
    if (!whole.ok()) return absl::DataLossError(absl::StrCat("resume: cycle ", c.cycle(), "'s map: ", whole.status().message()));
    last_map = *std::move(whole);
    ++(c.plan_request().mode() == v1::PLAN_MODE_COVERAGE ? coverage_cycles_ : exploration_cycles_);
    const v1::PlanResponse& r = c.plan_response();
    if (r.status() == v1::PLAN_STATUS_NO_PATH) ++no_path_cycles_;
    if (!c.has_plan_response() || r.status() == v1::PLAN_STATUS_NO_PATH) ++failed_cycles_;
  }
  if (!cycles.empty()) {
    const v1::RecordedPlanningCycle& c = cycles.back();
    cycles_ = static_cast<int>(c.cycle()) + 1;
    mission_state_ = c.plan_response().state();
    last_global_direction_ = c.plan_request().last_global_direction();
    if (c.plan_response().status() == v1::PLAN_STATUS_OK) last_global_direction_ = c.plan_response().global_direction();
    auto map = VoxelMap::FromSnapshotContent(last_map, map_->options());
    if (!map.ok()) return absl::DataLossError(absl::StrCat("resume: the last map: ", map.status().message()));
    *map_ = std::move(*map);
    if (c.has_predict_response() && c.predict_response().has_predicted_surface()) {
      auto cloud = FromProto(c.predict_response().predicted_surface(), "predicted_surface");
      if (cloud.ok() && !cloud->empty()) {
        last_predict_request_ = c.predict_request();
        last_prediction_ = c.predict_response();
        prediction_cloud_ = std::move(*cloud);
        plan_prediction_cells_ = PredictionCells(prediction_cloud_);
        have_prediction_ = true;
      }
    }
  }

  // Coverage and the timeline again, image by image.
  const double t_end = std::max(last->time_s, dataset_->images().empty() ? 0.0 : dataset_->images().back().time_s);
  std::size_t next_image = 0, next_row = 0;
  double path_at_row = 0.0;
  const auto add_images_until = [&](double t) {
    for (; next_image < dataset_->images().size() && dataset_->images()[next_image].time_s <= t + 1e-9; ++next_image) {
      const CapturedImage& image = dataset_->images()[next_image];
      if (evaluator_ != nullptr) evaluator_->AddView(image.T_W_C);
      capture_points_.push_back(image.pose.position_m);
      capture_policy_.Taken(image.time_s, image.pose);
    }
  };
  for (double t = 0.0; t <= t_end + 1e-9; t += o_.timeline_period_s) {
    add_images_until(t);
    for (; next_row + 1 < path_points_.size() && row_times[next_row + 1] <= t + 1e-9; ++next_row) {
      path_at_row += (path_points_[next_row + 1] - path_points_[next_row]).norm();
    }
    timeline_.push_back({t, path_at_row, coverage(),
                         static_cast<int64_t>(next_image)});
    next_timeline_s_ = t + o_.timeline_period_s;
  }
  add_images_until(t_end);

  // The drone at rest where it was last seen, planning at once.
  VehicleState state = *last;
  state.time_s = t_end;
  state.velocity_mps.setZero();
  RETURN_IF_ERROR(vehicle_->Restore(state));
  last_position_ = state.position_m;
  RETURN_IF_ERROR(OpenLogs(trajectory, collisions));
  ++resumes_;
  trajectory_csv_ << absl::StrFormat("%.3f,%.4f,%.4f,%.4f,%.5f,0,0,0,%d,resume\n", t_end, state.position_m.x(),
                                     state.position_m.y(), state.position_m.z(), state.yaw_rad, cycles_);
  trajectory_csv_.flush();
  Hover(0.0);
  resume_pending_ = true;
  next_predict_s_ = next_progress_s_ = t_end;
  next_row_s_ = t_end + o_.trajectory_period_s;
  last_cycle_s_ = last_progress_s_ = t_end;
  Log(absl::StrFormat("resuming the mission in %s at t %.1f s: %d images, %d planning cycles, path %.1f m, "
                      "coverage %.1f %%; the drone held its position at (%.2f, %.2f, %.2f)",
                      dir, t_end, static_cast<int>(dataset_->images().size()), cycles_, path_length_,
                      100.0 * coverage(), state.position_m.x(), state.position_m.y(),
                      state.position_m.z()));
  return Sense();
}

}  // namespace predrecon::client::internal
