// predrecon-bench-atsp: measures the planner's ATSP solver
// (planner_service/tsp/atsp.h) and prints a Markdown table:
//  - every TSPLIB ATSP instance in --tsplib_dir against its proven optimum
//    (OPTIMA.txt there), solved as a closed tour;
//  - random planner-like instances (--planner_sizes, Euclidean 3-D viewpoints
//    with yaw, start-row and asymmetric terms, free return to node 0), solved
//    as an open path from node 0, against the best of a few long runs.
// Each row gives our cost and gap, the median wall time of --repeats solves,
// and, to show what the local search buys, the gaps of the greedy start
// tour, of plain nearest neighbour, and of nearest neighbour + a textbook
// 2-opt that treats the costs as symmetric (its real, asymmetric cost shown).
//
//   predrecon-bench-atsp [--tsplib_dir=../shared/data/tsplib] [--repeats=5]
//                        [--tsplib_budget_ms=100] [--tsplib_stall=10000]
//                        [--planner_budget_ms=10] [--planner_sizes=50,100,200]
// Run from the repository root for the default data directory.
#include <algorithm>
#include <cstdio>
#include <filesystem>
#include <limits>
#include <iostream>
#include <string>
#include <vector>

#include "absl/flags/flag.h"
#include "absl/strings/numbers.h"
#include "absl/strings/str_format.h"
#include "absl/strings/str_split.h"
#include "absl/time/clock.h"
#include "core/cli.h"
#include "planner_service/tsp/atsp.h"
#include "planner_service/tsp/internal/instances.h"
#include "planner_service/tsp/tsplib.h"

ABSL_FLAG(std::string, tsplib_dir, "../shared/data/tsplib",
          "directory of TSPLIB *.atsp files and their OPTIMA.txt; empty: skip TSPLIB");
ABSL_FLAG(int, repeats, 5, "solves per instance; the table shows the median time");
ABSL_FLAG(int, tsplib_budget_ms, 100, "AtspOptions.time_budget of each TSPLIB solve, milliseconds");
ABSL_FLAG(int64_t, tsplib_stall, 10000, "AtspOptions.max_stalled_iterations of each TSPLIB solve");
ABSL_FLAG(int, planner_budget_ms, 10, "AtspOptions.time_budget of each planner-like solve, milliseconds");
ABSL_FLAG(int64_t, planner_stall, predrecon::planner::AtspOptions().max_stalled_iterations,
          "AtspOptions.max_stalled_iterations of each planner-like solve");
ABSL_FLAG(std::string, planner_sizes, "50,100,200", "sizes of the random planner-like instances; empty: none");
ABSL_FLAG(int, planner_instances, 2, "random planner-like instances per size");
ABSL_FLAG(int, reference_runs, 4, "long runs (other seeds) whose best is a planner-like instance's reference");
ABSL_FLAG(int, reference_ms, 1000, "time budget of each reference run, milliseconds");

namespace {

using predrecon::planner::AtspForm;
using predrecon::planner::AtspOptions;
using predrecon::planner::AtspResult;

double Cost(const Eigen::MatrixXd& c, const std::vector<int>& order, AtspForm form) {
  return *predrecon::planner::AtspOrderCost(c, order, form);
}

std::vector<int> NearestNeighbour(const Eigen::MatrixXd& c, AtspForm form) {
  const int n = static_cast<int>(c.rows());
  std::vector<int> order = {0};
  std::vector<char> used(n, 0);
  used[0] = 1;
  for (int step = 1; step < n; ++step) {
    int best = -1;
    for (int j = 0; j < n; ++j) {
      if (!used[j] && (best < 0 || c(order.back(), j) < c(order.back(), best))) best = j;
    }
    used[best] = 1;
    order.push_back(best);
  }
  return order;
}

// Textbook 2-opt on the closed tour with the symmetric gain
// c(a,b) + c(d,e) - c(a,d) - c(b,e): it ignores that the reversed segment's
// arcs change direction, which is what an ATSP solver must not do. First
// improvement, at most 50 passes (it can cycle on asymmetric costs).
std::vector<int> NaiveTwoOpt(const Eigen::MatrixXd& c, AtspForm form, std::vector<int> tour) {
  Eigen::MatrixXd m = c;
  if (form == AtspForm::kOpenPath) m.col(0).setZero();
  const int n = static_cast<int>(tour.size());
  for (int pass = 0; pass < 50; ++pass) {
    bool improved = false;
    for (int i = 0; i + 2 < n; ++i) {
      for (int j = i + 2; j < n; ++j) {
        const int a = tour[i], b = tour[i + 1], d = tour[j], e = tour[(j + 1) % n];
        if (e == a) continue;
        if (m(a, b) + m(d, e) - m(a, d) - m(b, e) > 1e-9) {
          std::reverse(tour.begin() + i + 1, tour.begin() + j + 1);
          improved = true;
        }
      }
    }
    if (!improved) break;
  }
  return tour;
}

struct Row {
  std::string instance;
  AtspOptions options;
  int n = 0;
  double reference = 0.0;
  bool reference_is_optimum = true;
  AtspResult result;
  double median_ms = 0.0;
  double max_ms = 0.0;
  double nn_cost = 0.0;
  double nn_two_opt_cost = 0.0;
};

Row Measure(const std::string& name, const Eigen::MatrixXd& c, const AtspOptions& options, double reference,
            bool reference_is_optimum) {
  const AtspForm form = options.form;
  Row row;
  row.options = options;
  row.instance = name;
  row.n = static_cast<int>(c.rows());
  row.reference = reference;
  row.reference_is_optimum = reference_is_optimum;
  std::vector<double> times;
  for (int r = 0; r < std::max(1, absl::GetFlag(FLAGS_repeats)); ++r) {
    const absl::Time start = absl::Now();
    absl::StatusOr<AtspResult> result = predrecon::planner::SolveAtsp(c, options);
    times.push_back(absl::ToDoubleMilliseconds(absl::Now() - start));
    if (!result.ok()) {
      std::cerr << name << ": " << result.status() << "\n";
      std::exit(1);
    }
    row.result = *result;
  }
  std::sort(times.begin(), times.end());
  row.median_ms = times[times.size() / 2];
  row.max_ms = times.back();
  const std::vector<int> nn = NearestNeighbour(c, form);
  row.nn_cost = Cost(c, nn, form);
  row.nn_two_opt_cost = Cost(c, NaiveTwoOpt(c, form, nn), form);
  return row;
}

double Gap(double cost, double reference) {
  return reference > 0.0 ? 100.0 * (cost - reference) / reference : (cost > reference ? 100.0 : 0.0);
}

void PrintRows(const std::vector<Row>& rows) {
  std::printf(
      "| instance | n | optimum | our cost | gap %% | median ms | max ms | budget ms | stall limit | stop | kicks | "
      "greedy start gap %% | NN gap %% | NN + naive 2-opt gap %% |\n");
  std::printf("|---|---:|---:|---:|---:|---:|---:|---:|---:|---|---:|---:|---:|---:|\n");
  for (const Row& r : rows) {
    const auto& s = r.result.summary;
    std::printf("| %s | %d | %s%s | %.6g | %.2f | %.2f | %.2f | %.0f | %lld | %s | %lld | %.1f | %.1f | %.1f |\n",
                r.instance.c_str(), r.n, absl::StrFormat("%.6g", r.reference).c_str(),
                r.reference_is_optimum ? "" : " (ref)", s.cost, Gap(s.cost, r.reference), r.median_ms, r.max_ms,
                absl::ToDoubleMilliseconds(r.options.time_budget),
                static_cast<long long>(r.options.max_stalled_iterations),
                predrecon::planner::AtspTerminationName(s.termination).c_str(),
                static_cast<long long>(s.iterations), Gap(s.initial_cost, r.reference), Gap(r.nn_cost, r.reference),
                Gap(r.nn_two_opt_cost, r.reference));
  }
}

}  // namespace

int main(int argc, char** argv) {
  predrecon::ParseCommandLine(argc, argv,
                              "Benchmarks the ATSP solver on TSPLIB and planner-like instances (Markdown).\n"
                              "Usage: predrecon-bench-atsp [--tsplib_dir=DIR] [--repeats=5] [--tsplib_budget_ms=100]\n"
                              "       [--planner_budget_ms=10] [--planner_sizes=50,100,200]",
                              "tools/bench_atsp_main.cc");
  std::vector<Row> rows;
  const std::string dir = absl::GetFlag(FLAGS_tsplib_dir);
  if (!dir.empty()) {
    auto optima = predrecon::planner::ReadTsplibOptima(dir + "/OPTIMA.txt");
    if (!optima.ok()) {
      std::cerr << "predrecon-bench-atsp: " << optima.status() << " (set --tsplib_dir, or empty to skip)\n";
      return 1;
    }
    std::vector<std::filesystem::path> files;
    for (const auto& entry : std::filesystem::directory_iterator(dir)) {
      if (entry.path().extension() == ".atsp") files.push_back(entry.path());
    }
    std::vector<std::pair<int, std::filesystem::path>> by_size;
    for (const auto& path : files) {
      auto instance = predrecon::planner::ReadTsplibAtsp(path.string());
      if (!instance.ok()) {
        std::cerr << "predrecon-bench-atsp: " << instance.status() << "\n";
        return 1;
      }
      const std::string name = path.stem().string();
      if (!optima->count(name)) {
        std::cerr << "predrecon-bench-atsp: no optimum for " << name << " in OPTIMA.txt\n";
        return 1;
      }
      by_size.emplace_back(static_cast<int>(instance->costs.rows()), path);
    }
    std::sort(by_size.begin(), by_size.end());
    for (const auto& [n, path] : by_size) {
      auto instance = predrecon::planner::ReadTsplibAtsp(path.string());
      const std::string name = path.stem().string();
      AtspOptions options;
      options.form = AtspForm::kClosedTour;
      options.time_budget = absl::Milliseconds(absl::GetFlag(FLAGS_tsplib_budget_ms));
      options.max_stalled_iterations = absl::GetFlag(FLAGS_tsplib_stall);
      rows.push_back(Measure(name, instance->costs, options, optima->at(name), true));
    }
  }

  std::vector<int> sizes;
  for (absl::string_view s : absl::StrSplit(absl::GetFlag(FLAGS_planner_sizes), ',', absl::SkipWhitespace())) {
    int n = 0;
    if (!absl::SimpleAtoi(s, &n) || n < 1) {
      std::cerr << "predrecon-bench-atsp: bad --planner_sizes entry '" << s << "'\n";
      return 1;
    }
    sizes.push_back(n);
  }
  for (int n : sizes) {
    for (int k = 1; k <= absl::GetFlag(FLAGS_planner_instances); ++k) {
      const Eigen::MatrixXd c = predrecon::planner::internal::PlannerLikeCostMatrix(n, 1000 * n + k);
      // Reference: the best of a few long runs with other seeds.
      double reference = std::numeric_limits<double>::infinity();
      for (int r = 0; r < absl::GetFlag(FLAGS_reference_runs); ++r) {
        AtspOptions options;
        options.form = AtspForm::kOpenPath;
        options.seed = 7777 + r;
        options.time_budget = absl::Milliseconds(absl::GetFlag(FLAGS_reference_ms));
        options.max_stalled_iterations = 1000000000;
        reference = std::min(reference, predrecon::planner::SolveAtsp(c, options)->summary.cost);
      }
      AtspOptions options;
      options.form = AtspForm::kOpenPath;
      options.time_budget = absl::Milliseconds(absl::GetFlag(FLAGS_planner_budget_ms));
      options.max_stalled_iterations = absl::GetFlag(FLAGS_planner_stall);
      rows.push_back(Measure(absl::StrFormat("planner-%d-%d", n, k), c, options, reference, false));
    }
  }
  PrintRows(rows);
  std::printf(
      "\nTSPLIB rows: closed tours, gap to the proven optimum. Planner rows: open paths from node 0, gap to "
      "\"(ref)\", the best of %d runs of %d ms with other seeds (no stall limit). Times: wall clock of SolveAtsp, "
      "median and max of %d solves, one thread; the search ends on the stall limit or the budget, whichever comes "
      "first (\"stop\"). Baselines from node 0 on the same costs.\n",
      absl::GetFlag(FLAGS_reference_runs), absl::GetFlag(FLAGS_reference_ms), absl::GetFlag(FLAGS_repeats));
  return 0;
}
