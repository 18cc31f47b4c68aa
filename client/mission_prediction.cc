// The mission's surface prediction client: the map's surface to the SPM,
// its answer as M_P, and whether it changed enough to replan.
#include "client/internal/mission_loop.h"

#include <algorithm>

#include "absl/strings/str_cat.h"
#include "absl/strings/str_format.h"
#include "client/services.h"
#include "core/point_cloud_io.h"
#include "core/proto_convert.h"
#include "core/status_macros.h"

namespace predrecon::client::internal {

namespace {

constexpr double kPredictionCell_m = 0.5;

int64_t CellKey(const Eigen::Vector3i& c) {
  return (int64_t{c.x()} & 0x1FFFFF) | ((int64_t{c.y()} & 0x1FFFFF) << 21) | ((int64_t{c.z()} & 0x1FFFFF) << 42);
}

Eigen::Vector3i CellOf(const Eigen::Vector3f& p) {
  return (p / static_cast<float>(kPredictionCell_m)).array().floor().cast<int>();
}

}  // namespace

absl::flat_hash_set<int64_t> PredictionCells(const PointCloud3f& cloud) {
  absl::flat_hash_set<int64_t> cells;
  for (const auto& p : cloud.points_m) cells.insert(CellKey(CellOf(p)));
  return cells;
}

double UnmatchedShare(const PointCloud3f& cloud, const absl::flat_hash_set<int64_t>& cells) {
  if (cloud.empty()) return 0.0;
  int64_t unmatched = 0;
  for (const auto& p : cloud.points_m) {
    const Eigen::Vector3i c = CellOf(p);
    bool near = false;
    for (int dz = -1; dz <= 1 && !near; ++dz)
      for (int dy = -1; dy <= 1 && !near; ++dy)
        for (int dx = -1; dx <= 1 && !near; ++dx) near = cells.contains(CellKey(c + Eigen::Vector3i(dx, dy, dz)));
    if (!near) ++unmatched;
  }
  return static_cast<double>(unmatched) / cloud.size();
}


absl::Status Mission::Predict() {
  next_predict_s_ = now() + o_.predict_period_s;
  const Bounds3d target = FromProto(config_.target_bounds());
  const Bounds3d near_target(target.min() - Eigen::Vector3d::Constant(1.0), target.max() + Eigen::Vector3d::Constant(1.0));
  PointCloud3f surface;
  for (const Eigen::Vector3f& p : map_->SurfacePoints(false).points_m) {
    if (p.z() > config_.ground_height_m() + 0.3 && near_target.contains(p.cast<double>())) surface.points_m.push_back(p);
  }
  if (surface.size() < 64) return absl::OkStatus();  // too little seen yet
  surface = Downsample(surface, static_cast<std::size_t>(o_.spm_input_points), predictions_);
  if (o_.prior != PriorSource::kPredicted) return UseMapAsPrior(std::move(surface));
  v1::PredictRequest request;
  request.set_drone_id(o_.drone_id);
  request.set_request_id(absl::StrCat("predict-", predictions_));
  *request.mutable_partial_surface() = ToProto(surface);
  *request.mutable_pose() = ToProto(vehicle_->state().pose());
  const auto t0 = Clock::now();
  absl::StatusOr<v1::PredictResponse> response =
      services_->Predict(request, absl::Milliseconds(1000.0 * o_.predict_timeout_s));
  const double ms = MsSince(t0);
  stats_.Add("spm_rpc", ms);
  ++predictions_;
  RETURN_IF_ERROR(FlyWhileComputing(ms, o_.predict_latency_s));
  if (!response.ok()) {
    const absl::StatusCode code = response.status().code();
    if (code == absl::StatusCode::kUnimplemented) {
      spm_state_ = SpmState::kOff;
      Log(absl::StrCat("SurfacePrediction answered UNIMPLEMENTED (", response.status().message(),
                       "): no surface prediction this mission; the planner explores instead (exploration mode)"));
    } else if (code == absl::StatusCode::kUnavailable) {
      if (spm_state_ != SpmState::kRetry) {
        Log(absl::StrCat("SurfacePrediction is UNAVAILABLE (", response.status().message(), "): ",
                         have_prediction_ ? "keeping the last prediction" : "exploring", " and retrying every ",
                         o_.predict_period_s, " s"));
      }
      spm_state_ = SpmState::kRetry;
    } else {
      ++spm_errors_;
      if (spm_errors_ <= 3) {
        Log(absl::StrCat("SurfacePrediction failed (", response.status().ToString(), "); ",
                         have_prediction_ ? "keeping the last prediction" : "exploring meanwhile"));
      }
    }
    return absl::OkStatus();
  }
  if (response->timings().inference_ms() > 0) stats_.Add("spm_inference", response->timings().inference_ms());
  auto cloud = FromProto(response->predicted_surface(), "predicted_surface");
  if (!cloud.ok() || cloud->empty()) {
    ++spm_errors_;
    Log(absl::StrCat("SurfacePrediction returned ", cloud.ok() ? "an empty prediction" : cloud.status().ToString(),
                     "; ignored"));
    return absl::OkStatus();
  }
  if (spm_state_ != SpmState::kActive) {
    Log(absl::StrCat("surface prediction from model ", response->model_id(), " ", response->model_version(), ": ",
                     cloud->size(), " points; planning in coverage mode"));
  }
  spm_state_ = SpmState::kActive;
  last_predict_request_ = std::move(request);
  last_prediction_ = std::move(*response);
  return Accept(std::move(*cloud));
}

// A new M_P (last_prediction_ and last_predict_request_ already set): a
// replan when it changed against the one the current plan used, and its PLY.
absl::Status Mission::Accept(PointCloud3f cloud) {
  const double changed = have_prediction_
                             ? std::max(UnmatchedShare(cloud, plan_prediction_cells_),
                                        UnmatchedShare(prediction_cloud_, PredictionCells(cloud)))
                             : 1.0;
  if (changed > o_.prediction_change_share) prediction_changed_ = true;
  if (platform_.listener != nullptr) platform_.listener->OnPrediction(cloud);
  prediction_cloud_ = std::move(cloud);
  have_prediction_ = true;
  if (o_.prediction_every > 0 && (predictions_written_++ % o_.prediction_every) == 0) {
    const std::string path = absl::StrFormat("%s/predictions/prediction_%04d_cycle_%04d.ply", o_.out_dir,
                                             predictions_ - 1, cycles_);
    RETURN_IF_ERROR(WritePly(path, prediction_cloud_));
  }
  return absl::OkStatus();
}

// kObservedMap and kOrbitMap: the map's own surface is M_P, no service call.
absl::Status Mission::UseMapAsPrior(PointCloud3f surface) {
  ++predictions_;
  const bool first = !have_prediction_;
  if (o_.prior == PriorSource::kOrbitMap) {
    spm_state_ = SpmState::kOff;  // the coarse model of the orbit, kept from now on
    Log(absl::StrCat("coarse model from the predefined orbit: ", surface.size(),
                     " map surface points; planning the coverage of it from now on"));
  } else if (first) {
    Log(absl::StrCat("no surface prediction: the map's own surface (", surface.size(),
                     " points, refreshed every ", o_.predict_period_s, " s) is what the planner covers"));
  }
  last_prediction_.Clear();
  last_prediction_.set_model_id(o_.prior == PriorSource::kOrbitMap ? "orbit-map" : "observed-map");
  *last_prediction_.mutable_predicted_surface() = ToProto(surface);
  last_predict_request_.Clear();
  return Accept(std::move(surface));
}

}  // namespace predrecon::client::internal
