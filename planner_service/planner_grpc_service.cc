#include "planner_service/planner_grpc_service.h"

#include <exception>

#include "absl/strings/str_cat.h"
#include "absl/time/clock.h"
#include "core/grpc/grpc_status.h"
#include "core/proto_convert.h"
#include "core/status_macros.h"

namespace predrecon::planner {

absl::StatusOr<v1::PlanResponse> PlanFromRequest(Planner& planner, const v1::PlanRequest& request,
                                                 const RequestLimits& limits, const StopCondition& stop) {
  const absl::Time validate_start = absl::Now();
  RETURN_IF_ERROR(ValidatePlanRequest(request, limits));
  RETURN_IF_ERROR(stop.Check("planning"));
  double validate_ms = absl::ToDoubleMilliseconds(absl::Now() - validate_start);

  PlanInput input;
  input.drone_id = request.drone_id();
  input.request_id = request.request_id();
  const absl::Time decode_start = absl::Now();
  absl::StatusOr<SnapshotContent> map = DecodeSnapshot(request.map(), "map");
  if (!map.ok()) return map.status();
  input.map = std::move(*map);
  input.map_crc32 = request.map().payload_crc32();
  input.decode_ms = absl::ToDoubleMilliseconds(absl::Now() - decode_start);
  const absl::Time convert_start = absl::Now();
  if (request.has_predicted_surface()) {
    auto cloud = FromProto(request.predicted_surface(), "predicted_surface");
    if (!cloud.ok()) return cloud.status();
    input.predicted_surface = std::move(*cloud);
  }
  input.pose = FromProto(request.pose());
  input.velocity_mps = FromProto(request.velocity_mps());
  input.acceleration_mps2 = FromProto(request.acceleration_mps2());
  input.last_global_direction = FromProto(request.last_global_direction());
  input.config = request.config();
  input.params = request.params();
  input.mode = request.mode();
  input.time_s = request.time_s();
  input.state = request.state();
  validate_ms += absl::ToDoubleMilliseconds(absl::Now() - convert_start);

  // A planner bug must not reach gRPC as an anonymous UNKNOWN: name it.
  absl::StatusOr<v1::PlanResponse> plan = absl::InternalError("planner did not run");
  try {
    plan = planner.Plan(input, stop);
  } catch (const std::exception& e) {
    plan = absl::InternalError(absl::StrCat("planner failed: ", e.what()));
  }
  if (!plan.ok()) return plan.status();
  // Never a late answer: past the deadline the client has given up anyway.
  RETURN_IF_ERROR(stop.Check("planning"));
  plan->set_request_id(request.request_id());
  plan->mutable_timings()->set_validate_ms(validate_ms);
  return plan;
}

grpc::Status PlannerService::Plan(grpc::ServerContext* context, const v1::PlanRequest* request,
                                  v1::PlanResponse* response) {
  const absl::Time received = absl::Now();
  absl::StatusOr<v1::PlanResponse> plan = PlanFromRequest(*planner_, *request, limits_, StopConditionFor(context));
  if (!plan.ok()) return ToGrpcStatus(plan.status());
  *response = std::move(*plan);
  response->mutable_timings()->set_total_ms(absl::ToDoubleMilliseconds(absl::Now() - received));
  return grpc::Status::OK;
}

}  // namespace predrecon::planner
