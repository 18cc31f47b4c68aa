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

// The service's whole path without a gRPC call: validation, snapshot
// decoding, conversion to domain types and `planner`, stopping on `stop`.
// PlannerService::Plan is this plus the call's deadline, cancellation and
// timings; the fuzz targets (fuzz/) call it directly. Errors as Plan's.
absl::StatusOr<v1::PlanResponse> PlanFromRequest(Planner& planner, const v1::PlanRequest& request,
                                                 const RequestLimits& limits, const StopCondition& stop);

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
