// Planner over gRPC: a thin adapter that validates the request, decodes the
// map snapshot, converts to domain types, calls a Planner and fills in the
// response's timings. Bad input (including a corrupted snapshot) gets
// INVALID_ARGUMENT naming the field; a deadline that passes while planning
// ends with DEADLINE_EXCEEDED, never a late answer.
#pragma once

#include "core/validation.h"
#include "planner_service/planner.h"
#include "predrecon/v1/planner.grpc.pb.h"

namespace predrecon::planner {

class PlannerService final : public v1::Planner::Service {
 public:
  // Borrows `planner`, which must outlive the service.
  PlannerService(Planner* planner, RequestLimits limits = {}) : planner_(planner), limits_(limits) {}

  grpc::Status Plan(grpc::ServerContext* context, const v1::PlanRequest* request,
                    v1::PlanResponse* response) override;

 private:
  Planner* planner_;
  RequestLimits limits_;
};

}  // namespace predrecon::planner
