// Fuzz target "plan_request": Planner.Plan end to end. The input is a
// serialized PlanRequest whose map.payload holds the raw map content
// (SealSnapshot deflates it and sets the CRC, so mutated maps reach the
// planner); then the service's own path, PlanFromRequest: validation, snapshot
// decoding, conversion and the hierarchical planner (every stage: uncovered
// surface, GHPR, clustering, viewpoints, ATSP, local path, trajectory).
//
// Budgets, so that one input costs at most a fraction of a second: the
// request's own count and time budgets are capped (at most 8 global clusters,
// 12 viewpoints per cluster, 20 ms of ATSP and of A* per query), and the call
// gets a deadline of PREDRECON_FUZZ_PLAN_DEADLINE_MS (default 1000 ms), as a
// gRPC call would. The planner must honour it: scripts/fuzz.sh runs with a
// libFuzzer -timeout several times longer, so a planner that runs on past its
// deadline is reported as a hang. No drone cache and one thread: every input
// is planned from scratch, as its reproducer will be.
//
// Built with PREDRECON_FUZZ_VALIDATION_ONLY it is the target "plan_validation":
// the same path with a planner that answers UNIMPLEMENTED at once, so that
// validation, decoding and conversion get millions of inputs.
#include <algorithm>
#include <cstdio>
#include <cstdlib>
#include <memory>

#include "absl/time/time.h"
#include "fuzz/fuzz_support.h"
#include "planner_service/hierarchical_planner.h"
#include "planner_service/planner_grpc_service.h"

namespace {

predrecon::planner::Planner& ThePlanner() {
  static predrecon::planner::Planner* planner = [] {
#ifdef PREDRECON_FUZZ_VALIDATION_ONLY
    return predrecon::planner::MakeUnavailablePlanner("validation only").release();
#endif
    predrecon::planner::HierarchicalPlannerOptions options;
    options.cache_drones = 0;
    options.threads = 1;
    return predrecon::planner::MakeHierarchicalPlanner(options).release();
  }();
  return *planner;
}

absl::Duration Deadline() {
  static const absl::Duration d = [] {
    const char* v = std::getenv("PREDRECON_FUZZ_PLAN_DEADLINE_MS");
    return absl::Milliseconds(v != nullptr ? std::atof(v) : 1000.0);
  }();
  return d;
}

void CapBudgets(predrecon::v1::PlannerParams* p) {
  if (!p->has_max_global_clusters() || p->max_global_clusters() > 8) p->set_max_global_clusters(8);
  if (!p->has_viewpoints_per_cluster() || p->viewpoints_per_cluster() > 12) p->set_viewpoints_per_cluster(12);
  if (!p->has_atsp_time_budget_ms() || !(p->atsp_time_budget_ms() <= 20.0)) p->set_atsp_time_budget_ms(20.0);
  if (!p->has_astar_time_budget_ms() || !(p->astar_time_budget_ms() <= 20.0)) p->set_astar_time_budget_ms(20.0);
}

}  // namespace

extern "C" int LLVMFuzzerTestOneInput(const uint8_t* data, size_t size) {
  predrecon::fuzz::QuietProtobuf();
  predrecon::v1::PlanRequest request;
  if (!request.ParseFromArray(data, static_cast<int>(size))) return 0;
  if (request.has_map()) predrecon::fuzz::SealSnapshot(request.mutable_map());
  CapBudgets(request.mutable_params());
  const predrecon::StopCondition stop = predrecon::StopCondition::WithTimeout(Deadline());
  auto result = predrecon::planner::PlanFromRequest(ThePlanner(), request, predrecon::RequestLimits{}, stop);
  if (std::getenv("PREDRECON_FUZZ_VERBOSE") != nullptr) {
    std::fprintf(stderr, "%s\n", result.ok() ? "plan" : result.status().ToString().substr(0, 200).c_str());
  }
  return 0;
}
