// Fuzz target "tsplib": the TSPLIB ATSP reader (planner_service/tsp/tsplib.h)
// on arbitrary text, and the ATSP solver on what it accepts when small
// (n <= 40, 2 ms budget): the solver must answer a permutation of the nodes
// that starts at 0 for any costs the validator lets through.
#include <algorithm>
#include <cstdio>
#include <cstdlib>
#include <vector>

#include "fuzz/fuzz_support.h"
#include "planner_service/tsp/atsp.h"
#include "planner_service/tsp/tsplib.h"

extern "C" int LLVMFuzzerTestOneInput(const uint8_t* data, size_t size) {
  const absl::string_view text(reinterpret_cast<const char*>(data), size);
  absl::StatusOr<predrecon::planner::TsplibInstance> instance = predrecon::planner::ParseTsplibAtsp(text, "fuzz");
  if (!instance.ok()) return 0;
  const Eigen::MatrixXd& costs = instance->costs;
  if (costs.rows() > 40) return 0;
  for (const auto form : {predrecon::planner::AtspForm::kClosedTour, predrecon::planner::AtspForm::kOpenPath}) {
    if (!predrecon::planner::ValidateAtspCosts(costs, form).ok()) continue;
    predrecon::planner::AtspOptions options;
    options.form = form;
    options.time_budget = absl::Milliseconds(2);
    absl::StatusOr<predrecon::planner::AtspResult> result = predrecon::planner::SolveAtsp(costs, options);
    if (!result.ok()) continue;
    std::vector<int> order = result->order;
    std::sort(order.begin(), order.end());
    bool permutation = static_cast<int>(order.size()) == costs.rows();
    for (int i = 0; permutation && i < static_cast<int>(order.size()); ++i) permutation = order[i] == i;
    if (!permutation || (!result->order.empty() && result->order[0] != 0)) {
      std::fprintf(stderr, "SolveAtsp returned no permutation of %d nodes starting at 0\n",
                   static_cast<int>(costs.rows()));
      std::abort();
    }
  }
  return 0;
}
