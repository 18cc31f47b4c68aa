// The ground-truth "prediction".
#include "eval/oracle_predictor.h"

namespace predrecon::eval {

absl::StatusOr<spm::Prediction> OraclePredictor::Predict(const spm::PredictionInput& input,
                                                         const StopCondition& stop) {
  if (absl::Status s = stop.Check("prediction"); !s.ok()) return s;
  spm::Prediction p;
  p.predicted_surface = surface_;
  p.input_points = static_cast<uint32_t>(input.partial_surface.size());
  p.predicted_points = static_cast<uint32_t>(surface_.size());
  if (!surface_.empty()) {
    Eigen::AlignedBox3f box;
    Eigen::Vector3f sum = Eigen::Vector3f::Zero();
    for (const auto& q : surface_.points_m) {
      box.extend(q);
      sum += q;
    }
    p.extent_m = box.sizes().cast<double>();
    p.scale_m = p.extent_m.maxCoeff();
    p.centroid_m = (sum / static_cast<float>(surface_.size())).cast<double>();
  }
  return p;
}

absl::StatusOr<spm::ModelDescription> OraclePredictor::Describe() const {
  spm::ModelDescription d;
  d.model_id = "oracle-ground-truth";
  d.model_version = "1";
  d.architecture = "the simulator's ground-truth exterior surface (no network)";
  d.output_points = static_cast<uint32_t>(surface_.size());
  d.device = "cpu";
  return d;
}

}  // namespace predrecon::eval
