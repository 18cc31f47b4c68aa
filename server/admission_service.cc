#include "server/admission_service.h"

#include <string>

#include "core/grpc/grpc_status.h"

namespace predrecon {

grpc::Status AdmitCall(AdmissionController& controller, grpc::ServerContext* context, const std::string& drone_id,
                       AdmissionController::Ticket* ticket) {
  absl::StatusOr<AdmissionController::Ticket> admitted = controller.Admit(drone_id, StopConditionFor(context));
  if (admitted.ok()) {
    *ticket = std::move(*admitted);
    return grpc::Status::OK;
  }
  if (admitted.status().code() == absl::StatusCode::kResourceExhausted) {
    context->AddTrailingMetadata(kRetryPushbackKey,
                                 std::to_string(absl::ToInt64Milliseconds(controller.limits().retry_after)));
  }
  return ToGrpcStatus(admitted.status());
}

grpc::Status AdmittedPlannerService::Plan(grpc::ServerContext* context, const v1::PlanRequest* request,
                                          v1::PlanResponse* response) {
  AdmissionController::Ticket ticket;
  if (grpc::Status s = AdmitCall(*controller_, context, request->drone_id(), &ticket); !s.ok()) return s;
  return inner_->Plan(context, request, response);
}

grpc::Status AdmittedSurfacePredictionService::Predict(grpc::ServerContext* context, const v1::PredictRequest* request,
                                                       v1::PredictResponse* response) {
  AdmissionController::Ticket ticket;
  if (grpc::Status s = AdmitCall(*controller_, context, request->drone_id(), &ticket); !s.ok()) return s;
  return inner_->Predict(context, request, response);
}

}  // namespace predrecon
