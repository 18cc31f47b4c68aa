// A stand-in for the SPM that "predicts" the simulator's ground truth: the
// target's exterior surface, whatever the partial map. It is the upper bound
// of what a surface prediction can give the planner (a perfect SPM), for
// tests of the coverage mode and for comparing planners while no trained
// network is loaded (predrecon-fly --spm=oracle). Never a real prediction:
// the report names it.
//
// Thread-safety: Predict and Describe are const on shared data (thread-safe).
#pragma once

#include <memory>

#include "absl/status/statusor.h"
#include "core/geometry.h"
#include "spm_service/surface_predictor.h"

namespace predrecon::eval {

class OraclePredictor final : public spm::SurfacePredictor {
 public:
  // `surface`: ground-truth points with normals (world frame), e.g. from
  // sim::SampleExteriorSurface.
  explicit OraclePredictor(PointCloud3f surface) : surface_(std::move(surface)) {}

  absl::StatusOr<spm::Prediction> Predict(const spm::PredictionInput& input, const StopCondition& stop) override;
  absl::StatusOr<spm::ModelDescription> Describe() const override;

 private:
  PointCloud3f surface_;
};

}  // namespace predrecon::eval
