#include "spm_service/surface_predictor.h"

namespace predrecon::spm {
namespace {

class UnavailableSurfacePredictor final : public SurfacePredictor {
 public:
  explicit UnavailableSurfacePredictor(std::string reason) : reason_(std::move(reason)) {}
  absl::StatusOr<Prediction> Predict(const PredictionInput&, const StopCondition&) override {
    return absl::UnimplementedError(reason_);
  }
  absl::StatusOr<ModelDescription> Describe() const override { return absl::UnimplementedError(reason_); }

 private:
  std::string reason_;
};

}  // namespace

std::unique_ptr<SurfacePredictor> MakeUnavailableSurfacePredictor(std::string reason) {
  return std::make_unique<UnavailableSurfacePredictor>(std::move(reason));
}

}  // namespace predrecon::spm
