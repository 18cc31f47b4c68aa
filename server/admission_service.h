// The gRPC side of admission control (admission.h): Planner and
// SurfacePrediction services that admit each Plan / Predict call through an
// AdmissionController before handing it to the real service. A refused call
// ends at once with RESOURCE_EXHAUSTED, the controller's message (the limit
// and "retry after N ms") and the retry hint as gRPC's standard trailing
// metadata `grpc-retry-pushback-ms: N`; a call whose deadline passes while it
// is queued ends with DEADLINE_EXCEEDED, a cancelled one with CANCELLED.
// GetModelInfo is not admission-controlled (it does no work).
//
// Thread-safety: as the wrapped services.
#pragma once

#include <grpcpp/server_context.h>
#include <grpcpp/support/status.h>

#include "predrecon/v1/planner.grpc.pb.h"
#include "predrecon/v1/spm.grpc.pb.h"
#include "server/admission.h"

namespace predrecon {

// The trailing metadata key of the retry hint (gRPC's retry design, A6).
inline constexpr char kRetryPushbackKey[] = "grpc-retry-pushback-ms";

// Admits a call of `context` for `drone_id`; on refusal sets the pushback
// trailer on `context` and returns the status to end the call with.
grpc::Status AdmitCall(AdmissionController& controller, grpc::ServerContext* context, const std::string& drone_id,
                       AdmissionController::Ticket* ticket);

class AdmittedPlannerService final : public v1::Planner::Service {
 public:
  // Both borrowed; they must outlive this service.
  AdmittedPlannerService(v1::Planner::Service* inner, AdmissionController* controller)
      : inner_(inner), controller_(controller) {}
  grpc::Status Plan(grpc::ServerContext* context, const v1::PlanRequest* request,
                    v1::PlanResponse* response) override;

 private:
  v1::Planner::Service* inner_;
  AdmissionController* controller_;
};

class AdmittedSurfacePredictionService final : public v1::SurfacePrediction::Service {
 public:
  AdmittedSurfacePredictionService(v1::SurfacePrediction::Service* inner, AdmissionController* controller)
      : inner_(inner), controller_(controller) {}
  grpc::Status Predict(grpc::ServerContext* context, const v1::PredictRequest* request,
                       v1::PredictResponse* response) override;
  grpc::Status GetModelInfo(grpc::ServerContext* context, const v1::GetModelInfoRequest* request,
                            v1::ModelInfo* response) override {
    return inner_->GetModelInfo(context, request, response);
  }

 private:
  v1::SurfacePrediction::Service* inner_;
  AdmissionController* controller_;
};

}  // namespace predrecon
