// SurfacePrediction over gRPC: a thin adapter that validates the request,
// converts it to domain types, calls a SurfacePredictor and converts back.
// Bad input gets INVALID_ARGUMENT naming the field; the call's deadline and
// cancellation reach the predictor as a StopCondition.
#pragma once

#include <memory>

#include "core/validation.h"
#include "predrecon/v1/spm.grpc.pb.h"
#include "spm_service/surface_predictor.h"

namespace predrecon::spm {

// The service's Predict path without a gRPC call: validation, conversion,
// `predictor`, conversion back, stopping on `stop`.
// SurfacePredictionService::Predict is this plus the call's deadline,
// cancellation and total time; the fuzz targets (fuzz/) call it directly.
absl::StatusOr<v1::PredictResponse> PredictFromRequest(SurfacePredictor& predictor, const v1::PredictRequest& request,
                                                       const RequestLimits& limits, const StopCondition& stop);

class SurfacePredictionService final : public v1::SurfacePrediction::Service {
 public:
  // Borrows `predictor`, which must outlive the service.
  SurfacePredictionService(SurfacePredictor* predictor, RequestLimits limits = {})
      : predictor_(predictor), limits_(limits) {}

  grpc::Status Predict(grpc::ServerContext* context, const v1::PredictRequest* request,
                       v1::PredictResponse* response) override;
  grpc::Status GetModelInfo(grpc::ServerContext* context, const v1::GetModelInfoRequest* request,
                            v1::ModelInfo* response) override;

 private:
  SurfacePredictor* predictor_;
  RequestLimits limits_;
};

}  // namespace predrecon::spm
