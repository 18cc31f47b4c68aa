// The gRPC side of per-drone tokens (auth.h): Planner and SurfacePrediction
// services that check each call's `authorization: Bearer <token>` metadata
// against the Authorizer before handing it to the wrapped service. Plan and
// Predict need a token allowed for the request's drone_id (PERMISSION_DENIED
// otherwise); GetModelInfo needs any known token. A refused call ends at
// once, before admission control and before any work.
//
// Thread-safety: as the wrapped services; the Authorizer is thread-safe.
#pragma once

#include <grpcpp/server_context.h>
#include <grpcpp/support/status.h>

#include <string>

#include "predrecon/v1/planner.grpc.pb.h"
#include "predrecon/v1/spm.grpc.pb.h"
#include "server/auth.h"

namespace predrecon {

// The call's authorization metadata value, empty when it has none.
std::string AuthorizationOf(const grpc::ServerContext* context);

class AuthorizedPlannerService final : public v1::Planner::Service {
 public:
  // Both borrowed; they must outlive this service.
  AuthorizedPlannerService(v1::Planner::Service* inner, const Authorizer* authorizer)
      : inner_(inner), authorizer_(authorizer) {}
  grpc::Status Plan(grpc::ServerContext* context, const v1::PlanRequest* request,
                    v1::PlanResponse* response) override;

 private:
  v1::Planner::Service* inner_;
  const Authorizer* authorizer_;
};

class AuthorizedSurfacePredictionService final : public v1::SurfacePrediction::Service {
 public:
  AuthorizedSurfacePredictionService(v1::SurfacePrediction::Service* inner, const Authorizer* authorizer)
      : inner_(inner), authorizer_(authorizer) {}
  grpc::Status Predict(grpc::ServerContext* context, const v1::PredictRequest* request,
                       v1::PredictResponse* response) override;
  grpc::Status GetModelInfo(grpc::ServerContext* context, const v1::GetModelInfoRequest* request,
                            v1::ModelInfo* response) override;

 private:
  v1::SurfacePrediction::Service* inner_;
  const Authorizer* authorizer_;
};

}  // namespace predrecon
