#include "server/auth_service.h"

#include "core/grpc/grpc_status.h"

namespace predrecon {

std::string AuthorizationOf(const grpc::ServerContext* context) {
  const auto& metadata = context->client_metadata();
  auto it = metadata.find(kAuthorizationKey);
  if (it == metadata.end()) return {};
  return std::string(it->second.data(), it->second.size());
}

grpc::Status AuthorizedPlannerService::Plan(grpc::ServerContext* context, const v1::PlanRequest* request,
                                            v1::PlanResponse* response) {
  if (absl::Status s = authorizer_->Authorize(AuthorizationOf(context), request->drone_id()); !s.ok()) {
    return ToGrpcStatus(s);
  }
  return inner_->Plan(context, request, response);
}

grpc::Status AuthorizedSurfacePredictionService::Predict(grpc::ServerContext* context,
                                                         const v1::PredictRequest* request,
                                                         v1::PredictResponse* response) {
  if (absl::Status s = authorizer_->Authorize(AuthorizationOf(context), request->drone_id()); !s.ok()) {
    return ToGrpcStatus(s);
  }
  return inner_->Predict(context, request, response);
}

grpc::Status AuthorizedSurfacePredictionService::GetModelInfo(grpc::ServerContext* context,
                                                              const v1::GetModelInfoRequest* request,
                                                              v1::ModelInfo* response) {
  if (absl::Status s = authorizer_->Authenticate(AuthorizationOf(context)); !s.ok()) return ToGrpcStatus(s);
  return inner_->GetModelInfo(context, request, response);
}

}  // namespace predrecon
