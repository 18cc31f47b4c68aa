// Tests of the ATSP solver (planner_service/tsp/atsp.h): the heuristic
// against the Held–Karp reference on many small random instances in both
// forms, Held–Karp against brute force, determinism, thread-safety, the stop
// condition and time budget, validation, and the TSPLIB instances within 1 %
// of their optima.
#include "planner_service/tsp/atsp.h"

#include <algorithm>
#include <cmath>
#include <filesystem>
#include <limits>
#include <numeric>
#include <string>
#include <thread>
#include <vector>

#include "absl/strings/str_cat.h"
#include "absl/time/clock.h"
#include "gmock/gmock.h"
#include "gtest/gtest.h"
#include "planner_service/tsp/internal/construction.h"
#include "planner_service/tsp/internal/cost_matrix.h"
#include "planner_service/tsp/internal/instances.h"
#include "planner_service/tsp/internal/local_search.h"
#include "planner_service/tsp/internal/random.h"
#include "planner_service/tsp/internal/stop_poller.h"
#include "planner_service/tsp/tsplib.h"

namespace predrecon::planner {
namespace {

using internal::PlannerLikeCostMatrix;
using internal::RandomCostKind;
using internal::RandomCostMatrix;
using ::testing::HasSubstr;

// Checks that `order` is a permutation of 0..n-1 starting at 0 and that
// `cost` is its cost.
void ExpectValidOrder(const Eigen::MatrixXd& costs, const AtspResult& result, AtspForm form) {
  const int n = static_cast<int>(costs.rows());
  ASSERT_EQ(static_cast<int>(result.order.size()), n);
  if (n > 0) {
    EXPECT_EQ(result.order[0], 0);
  }
  std::vector<int> sorted = result.order;
  std::sort(sorted.begin(), sorted.end());
  for (int i = 0; i < n; ++i) ASSERT_EQ(sorted[i], i);
  absl::StatusOr<double> cost = AtspOrderCost(costs, result.order, form);
  ASSERT_TRUE(cost.ok()) << cost.status();
  EXPECT_NEAR(*cost, result.summary.cost, 1e-9 * std::max(1.0, std::abs(*cost)));
}

// Brute force over all orders starting at 0 (n <= 9).
double BruteForceOptimum(const Eigen::MatrixXd& costs, AtspForm form) {
  const int n = static_cast<int>(costs.rows());
  std::vector<int> order(n);
  std::iota(order.begin(), order.end(), 0);
  double best = std::numeric_limits<double>::infinity();
  do {
    best = std::min(best, *AtspOrderCost(costs, order, form));
  } while (std::next_permutation(order.begin() + 1, order.end()));
  return best;
}

AtspOptions WithForm(AtspForm form) {
  AtspOptions options;
  options.form = form;
  return options;
}

// Heuristic-only options (defaults otherwise) that end on their own limits,
// never on time, so that results do not depend on the machine.
AtspOptions HeuristicOptions(AtspForm form, uint64_t seed) {
  AtspOptions options;
  options.form = form;
  options.seed = seed;
  options.exact_max_nodes = 0;
  options.time_budget = absl::InfiniteDuration();
  options.max_iterations = 20000;
  return options;
}

std::string KindName(RandomCostKind kind) {
  switch (kind) {
    case RandomCostKind::kUniform:
      return "uniform";
    case RandomCostKind::kFewValues:
      return "few_values";
    case RandomCostKind::kMetricPlusSkew:
      return "metric_plus_skew";
  }
  return "?";
}

TEST(AtspOptionsTest, DefaultsAreValid) { EXPECT_TRUE(AtspOptions().Validate().ok()); }

TEST(AtspOptionsTest, BadFieldsAreNamed) {
  struct Case {
    void (*mutate)(AtspOptions*);
    const char* field;
  };
  const Case cases[] = {
      {[](AtspOptions* o) { o->time_budget = absl::Milliseconds(-1); }, "time_budget"},
      {[](AtspOptions* o) { o->exact_max_nodes = -1; }, "exact_max_nodes"},
      {[](AtspOptions* o) { o->exact_max_nodes = kMaxExactAtspNodes + 1; }, "exact_max_nodes"},
      {[](AtspOptions* o) { o->neighbours = 0; }, "neighbours"},
      {[](AtspOptions* o) { o->max_iterations = -1; }, "max_iterations"},
      {[](AtspOptions* o) { o->max_stalled_iterations = 0; }, "max_stalled_iterations"},
      {[](AtspOptions* o) { o->kick_max_segment = 0; }, "kick_max_segment"},
      {[](AtspOptions* o) { o->acceptance_temperature = -0.1; }, "acceptance_temperature"},
      {[](AtspOptions* o) { o->acceptance_temperature = std::numeric_limits<double>::quiet_NaN(); },
       "acceptance_temperature"},
  };
  for (const Case& c : cases) {
    AtspOptions options;
    c.mutate(&options);
    const absl::Status status = options.Validate();
    EXPECT_EQ(status.code(), absl::StatusCode::kInvalidArgument) << c.field;
    EXPECT_THAT(std::string(status.message()), HasSubstr(c.field));
    // SolveAtsp refuses them too.
    EXPECT_EQ(SolveAtsp(Eigen::MatrixXd::Zero(5, 5), options).status().code(), absl::StatusCode::kInvalidArgument);
  }
}

TEST(AtspValidationTest, RejectsBadMatricesNamingTheEntry) {
  EXPECT_THAT(std::string(ValidateAtspCosts(Eigen::MatrixXd::Zero(3, 4), AtspForm::kClosedTour).message()),
              HasSubstr("square"));
  Eigen::MatrixXd c = Eigen::MatrixXd::Ones(5, 5);
  c(2, 1) = -0.5;
  absl::Status status = ValidateAtspCosts(c, AtspForm::kClosedTour);
  EXPECT_EQ(status.code(), absl::StatusCode::kInvalidArgument);
  EXPECT_THAT(std::string(status.message()), HasSubstr("cost(2, 1)"));
  EXPECT_THAT(std::string(status.message()), HasSubstr("negative"));

  c(2, 1) = std::numeric_limits<double>::quiet_NaN();
  status = SolveAtsp(c, AtspOptions()).status();
  EXPECT_EQ(status.code(), absl::StatusCode::kInvalidArgument);
  EXPECT_THAT(std::string(status.message()), HasSubstr("cost(2, 1)"));

  c(2, 1) = 1.0;
  c(4, 3) = std::numeric_limits<double>::infinity();
  status = SolveAtspExact(c, AtspForm::kOpenPath).status();
  EXPECT_EQ(status.code(), absl::StatusCode::kInvalidArgument);
  EXPECT_THAT(std::string(status.message()), HasSubstr("cost(4, 3)"));
}

TEST(AtspValidationTest, DiagonalAndOpenPathReturnColumnAreIgnored) {
  Eigen::MatrixXd c = RandomCostMatrix(8, RandomCostKind::kUniform, 3);
  for (int i = 0; i < 8; ++i) c(i, i) = std::numeric_limits<double>::quiet_NaN();
  EXPECT_TRUE(ValidateAtspCosts(c, AtspForm::kClosedTour).ok());
  for (int i = 1; i < 8; ++i) c(i, 0) = std::numeric_limits<double>::infinity();
  EXPECT_FALSE(ValidateAtspCosts(c, AtspForm::kClosedTour).ok());
  EXPECT_TRUE(ValidateAtspCosts(c, AtspForm::kOpenPath).ok());
  absl::StatusOr<AtspResult> result = SolveAtsp(c, WithForm(AtspForm::kOpenPath));
  ASSERT_TRUE(result.ok()) << result.status();
  EXPECT_TRUE(std::isfinite(result->summary.cost));
}

TEST(AtspOrderCostTest, RejectsNonPermutations) {
  const Eigen::MatrixXd c = Eigen::MatrixXd::Ones(3, 3);
  EXPECT_FALSE(AtspOrderCost(c, std::vector<int>{0, 1}, AtspForm::kClosedTour).ok());
  EXPECT_FALSE(AtspOrderCost(c, std::vector<int>{0, 1, 1}, AtspForm::kClosedTour).ok());
  EXPECT_FALSE(AtspOrderCost(c, std::vector<int>{0, 1, 3}, AtspForm::kClosedTour).ok());
  EXPECT_DOUBLE_EQ(*AtspOrderCost(c, std::vector<int>{0, 2, 1}, AtspForm::kClosedTour), 3.0);
  EXPECT_DOUBLE_EQ(*AtspOrderCost(c, std::vector<int>{0, 2, 1}, AtspForm::kOpenPath), 2.0);
}

TEST(AtspSmallTest, ZeroToThreeNodes) {
  for (AtspForm form : {AtspForm::kClosedTour, AtspForm::kOpenPath}) {
    absl::StatusOr<AtspResult> r0 = SolveAtsp(Eigen::MatrixXd(0, 0), WithForm(form));
    ASSERT_TRUE(r0.ok());
    EXPECT_TRUE(r0->order.empty());
    EXPECT_EQ(r0->summary.cost, 0.0);

    absl::StatusOr<AtspResult> r1 = SolveAtsp(Eigen::MatrixXd::Constant(1, 1, 7.0), WithForm(form));
    ASSERT_TRUE(r1.ok());
    EXPECT_EQ(r1->order, std::vector<int>({0}));
    EXPECT_EQ(r1->summary.cost, 0.0);
    EXPECT_TRUE(r1->summary.optimal);
  }
  Eigen::MatrixXd c2(2, 2);
  c2 << 0, 3, 5, 0;
  EXPECT_EQ(SolveAtsp(c2, WithForm(AtspForm::kClosedTour))->summary.cost, 8.0);
  EXPECT_EQ(SolveAtsp(c2, WithForm(AtspForm::kOpenPath))->summary.cost, 3.0);

  // 0->1->2->0 costs 1+1+10 = 12; 0->2->1->0 costs 4+4+1 = 9 closed, but the
  // open paths are 2 and 8.
  Eigen::MatrixXd c3(3, 3);
  c3 << 0, 1, 4,  //
      1, 0, 1,    //
      10, 4, 0;
  absl::StatusOr<AtspResult> closed = SolveAtsp(c3, WithForm(AtspForm::kClosedTour));
  EXPECT_EQ(closed->order, std::vector<int>({0, 2, 1}));
  EXPECT_EQ(closed->summary.cost, 9.0);
  EXPECT_EQ(closed->summary.termination, AtspTermination::kTrivial);
  absl::StatusOr<AtspResult> open = SolveAtsp(c3, WithForm(AtspForm::kOpenPath));
  EXPECT_EQ(open->order, std::vector<int>({0, 1, 2}));
  EXPECT_EQ(open->summary.cost, 2.0);
  for (AtspForm form : {AtspForm::kClosedTour, AtspForm::kOpenPath}) {
    EXPECT_EQ(SolveAtspExact(c3, form)->summary.cost, BruteForceOptimum(c3, form));
  }
}

TEST(AtspExactTest, HeldKarpMatchesBruteForce) {
  for (RandomCostKind kind :
       {RandomCostKind::kUniform, RandomCostKind::kFewValues, RandomCostKind::kMetricPlusSkew}) {
    for (int n = 1; n <= 8; ++n) {
      for (uint64_t seed = 1; seed <= 4; ++seed) {
        const Eigen::MatrixXd c = RandomCostMatrix(n, kind, 1000 * n + seed);
        for (AtspForm form : {AtspForm::kClosedTour, AtspForm::kOpenPath}) {
          absl::StatusOr<AtspResult> exact = SolveAtspExact(c, form);
          ASSERT_TRUE(exact.ok()) << exact.status();
          ExpectValidOrder(c, *exact, form);
          EXPECT_NEAR(exact->summary.cost, BruteForceOptimum(c, form), 1e-9)
              << KindName(kind) << " n=" << n << " seed=" << seed;
          EXPECT_TRUE(exact->summary.optimal);
        }
      }
    }
  }
}

TEST(AtspExactTest, RefusesLargeInstances) {
  const absl::Status status =
      SolveAtspExact(Eigen::MatrixXd::Ones(kMaxExactAtspNodes + 1, kMaxExactAtspNodes + 1), AtspForm::kClosedTour)
          .status();
  EXPECT_EQ(status.code(), absl::StatusCode::kInvalidArgument);
}

TEST(AtspExactTest, DefaultOptionsUseHeldKarpUpToThreshold) {
  // The default threshold, with a time budget a loaded CI machine cannot
  // exhaust (Held-Karp is stopped by the budget like any other search).
  AtspOptions options;
  options.time_budget = absl::Seconds(30);
  const Eigen::MatrixXd c = RandomCostMatrix(12, RandomCostKind::kUniform, 99);
  absl::StatusOr<AtspResult> result = SolveAtsp(c, options);
  ASSERT_TRUE(result.ok());
  EXPECT_EQ(result->summary.termination, AtspTermination::kExact);
  EXPECT_TRUE(result->summary.optimal);
  EXPECT_NEAR(result->summary.cost, SolveAtspExact(c, AtspForm::kClosedTour)->summary.cost, 1e-9);

  const Eigen::MatrixXd c13 = RandomCostMatrix(13, RandomCostKind::kUniform, 99);
  absl::StatusOr<AtspResult> heuristic = SolveAtsp(c13, AtspOptions());
  ASSERT_TRUE(heuristic.ok());
  EXPECT_FALSE(heuristic->summary.optimal);
  EXPECT_NE(heuristic->summary.termination, AtspTermination::kExact);
}

// The heuristic (forced: exact_max_nodes = 0) finds the Held–Karp optimum.
class AtspHeuristicVsExactTest : public ::testing::TestWithParam<std::tuple<RandomCostKind, AtspForm>> {};

TEST_P(AtspHeuristicVsExactTest, FindsTheOptimum) {
  const auto [kind, form] = GetParam();
  int solved = 0;
  for (int n = 4; n <= 12; ++n) {
    for (uint64_t seed = 1; seed <= 12; ++seed) {
      const Eigen::MatrixXd c = RandomCostMatrix(n, kind, 7919 * n + seed);
      absl::StatusOr<AtspResult> exact = SolveAtspExact(c, form);
      ASSERT_TRUE(exact.ok()) << exact.status();
      absl::StatusOr<AtspResult> heuristic = SolveAtsp(c, HeuristicOptions(form, seed));
      ASSERT_TRUE(heuristic.ok()) << heuristic.status();
      ExpectValidOrder(c, *heuristic, form);
      EXPECT_FALSE(heuristic->summary.cut_short);
      EXPECT_FALSE(heuristic->summary.optimal);
      EXPECT_NEAR(heuristic->summary.cost, exact->summary.cost, 1e-9 * std::max(1.0, exact->summary.cost))
          << KindName(kind) << " n=" << n << " seed=" << seed;
      ++solved;
    }
  }
  EXPECT_EQ(solved, 9 * 12);
}

INSTANTIATE_TEST_SUITE_P(AllKindsBothForms, AtspHeuristicVsExactTest,
                         ::testing::Combine(::testing::Values(RandomCostKind::kUniform, RandomCostKind::kFewValues,
                                                              RandomCostKind::kMetricPlusSkew),
                                            ::testing::Values(AtspForm::kClosedTour, AtspForm::kOpenPath)),
                         [](const auto& info) {
                           return KindName(std::get<0>(info.param)) +
                                  (std::get<1>(info.param) == AtspForm::kOpenPath ? "_open" : "_closed");
                         });

TEST(AtspFormTest, OpenPathIsTheClosedTourWithFreeReturn) {
  for (uint64_t seed = 1; seed <= 5; ++seed) {
    Eigen::MatrixXd c = RandomCostMatrix(40, RandomCostKind::kMetricPlusSkew, seed);
    Eigen::MatrixXd free_return = c;
    free_return.col(0).setZero();
    absl::StatusOr<AtspResult> open = SolveAtsp(c, HeuristicOptions(AtspForm::kOpenPath, seed));
    absl::StatusOr<AtspResult> closed = SolveAtsp(free_return, HeuristicOptions(AtspForm::kClosedTour, seed));
    ASSERT_TRUE(open.ok() && closed.ok());
    ExpectValidOrder(c, *open, AtspForm::kOpenPath);
    EXPECT_EQ(open->order, closed->order);
    EXPECT_NEAR(open->summary.cost, closed->summary.cost, 1e-9);
    // The open path does not pay for returning, so it is no dearer than the tour.
    absl::StatusOr<AtspResult> tour = SolveAtsp(c, HeuristicOptions(AtspForm::kClosedTour, seed));
    EXPECT_LE(open->summary.cost, tour->summary.cost);
  }
}

TEST(AtspDeterminismTest, SameSeedSameTour) {
  const Eigen::MatrixXd c = PlannerLikeCostMatrix(120, 5);
  AtspOptions options = HeuristicOptions(AtspForm::kOpenPath, 42);
  options.max_iterations = 400;
  absl::StatusOr<AtspResult> a = SolveAtsp(c, options);
  absl::StatusOr<AtspResult> b = SolveAtsp(c, options);
  ASSERT_TRUE(a.ok() && b.ok());
  EXPECT_EQ(a->order, b->order);
  EXPECT_EQ(a->summary.cost, b->summary.cost);
  EXPECT_EQ(a->summary.iterations, b->summary.iterations);
  EXPECT_EQ(a->summary.moves, b->summary.moves);
  EXPECT_FALSE(a->summary.cut_short);
}

TEST(AtspDeterminismTest, ConcurrentSolvesMatchSequentialOnes) {
  constexpr int kThreads = 4;
  std::vector<Eigen::MatrixXd> matrices;
  std::vector<AtspResult> sequential;
  for (int t = 0; t < kThreads; ++t) {
    matrices.push_back(PlannerLikeCostMatrix(80, 100 + t));
    AtspOptions options = HeuristicOptions(AtspForm::kOpenPath, t);
    options.max_iterations = 300;
    sequential.push_back(*SolveAtsp(matrices.back(), options));
  }
  std::vector<AtspResult> concurrent(kThreads);
  std::vector<std::thread> threads;
  for (int t = 0; t < kThreads; ++t) {
    threads.emplace_back([&, t] {
      AtspOptions options = HeuristicOptions(AtspForm::kOpenPath, t);
      options.max_iterations = 300;
      concurrent[t] = *SolveAtsp(matrices[t], options);
    });
  }
  for (std::thread& th : threads) th.join();
  for (int t = 0; t < kThreads; ++t) EXPECT_EQ(concurrent[t].order, sequential[t].order) << t;
}

TEST(AtspTerminationTest, IterationLimit) {
  const Eigen::MatrixXd c = RandomCostMatrix(60, RandomCostKind::kUniform, 8);
  AtspOptions options = HeuristicOptions(AtspForm::kClosedTour, 1);
  options.max_iterations = 25;
  options.max_stalled_iterations = 1000000;
  absl::StatusOr<AtspResult> result = SolveAtsp(c, options);
  ASSERT_TRUE(result.ok());
  EXPECT_EQ(result->summary.termination, AtspTermination::kIterationLimit);
  EXPECT_EQ(result->summary.iterations, 25);
  EXPECT_FALSE(result->summary.cut_short);
  EXPECT_LE(result->summary.cost, result->summary.initial_cost);
}

TEST(AtspTerminationTest, ExpiredStopConditionReturnsAValidTourAtOnce) {
  const Eigen::MatrixXd c = RandomCostMatrix(300, RandomCostKind::kMetricPlusSkew, 4);
  const StopCondition expired(absl::Now() - absl::Seconds(1));
  const absl::Time start = absl::Now();
  absl::StatusOr<AtspResult> result = SolveAtsp(c, AtspOptions(), expired);
  const absl::Duration took = absl::Now() - start;
  ASSERT_TRUE(result.ok()) << result.status();
  ExpectValidOrder(c, *result, AtspForm::kClosedTour);
  EXPECT_TRUE(result->summary.cut_short);
  EXPECT_EQ(result->summary.termination, AtspTermination::kStopCondition);
  EXPECT_EQ(result->summary.iterations, 0);
  EXPECT_LT(took, absl::Milliseconds(1000));  // construction only (~2 ms); slack for a loaded machine
}

TEST(AtspTerminationTest, CancellationIsHonouredOnTheExactPathToo) {
  const Eigen::MatrixXd c = RandomCostMatrix(10, RandomCostKind::kUniform, 4);
  const StopCondition cancelled(absl::InfiniteFuture(), [] { return true; });
  absl::StatusOr<AtspResult> result = SolveAtsp(c, AtspOptions(), cancelled);
  ASSERT_TRUE(result.ok()) << result.status();
  ExpectValidOrder(c, *result, AtspForm::kClosedTour);
  EXPECT_TRUE(result->summary.cut_short);
  EXPECT_FALSE(result->summary.optimal);
  EXPECT_EQ(result->summary.termination, AtspTermination::kStopCondition);

  // The exact reference has no partial answer: it reports the stop.
  EXPECT_EQ(SolveAtspExact(c, AtspForm::kClosedTour, cancelled).status().code(), absl::StatusCode::kCancelled);
  EXPECT_EQ(SolveAtspExact(c, AtspForm::kClosedTour, StopCondition(absl::Now() - absl::Seconds(1))).status().code(),
            absl::StatusCode::kDeadlineExceeded);
}

TEST(AtspTerminationTest, TimeBudgetCutsTheSearch) {
  const Eigen::MatrixXd c = RandomCostMatrix(400, RandomCostKind::kUniform, 5);
  AtspOptions options;
  options.time_budget = absl::Milliseconds(30);
  options.max_stalled_iterations = 1000000000;
  absl::StatusOr<AtspResult> result = SolveAtsp(c, options);
  ASSERT_TRUE(result.ok());
  ExpectValidOrder(c, *result, AtspForm::kClosedTour);
  EXPECT_TRUE(result->summary.cut_short);
  EXPECT_EQ(result->summary.termination, AtspTermination::kTimeBudget);
  // Without the budget this would run for minutes; the slack is for a loaded
  // machine (ctest runs suites in parallel), where the start tour alone may
  // use up the 30 ms, so the cost need not have improved.
  EXPECT_LT(result->summary.time_ms, 30.0 + 1000.0);
  EXPECT_LE(result->summary.cost, result->summary.initial_cost);
}

TEST(AtspPlannerLikeTest, HundredNodesNearALongRunsBest) {
  for (uint64_t seed = 1; seed <= 3; ++seed) {
    const Eigen::MatrixXd c = PlannerLikeCostMatrix(100, seed);
    // The default options, with the budget lifted so that the machine's speed
    // does not matter: they end on the stall limit.
    AtspOptions options = WithForm(AtspForm::kOpenPath);
    options.time_budget = absl::InfiniteDuration();
    absl::StatusOr<AtspResult> result = SolveAtsp(c, options);
    ASSERT_TRUE(result.ok());
    ExpectValidOrder(c, *result, AtspForm::kOpenPath);
    EXPECT_EQ(result->summary.termination, AtspTermination::kStalled);
    EXPECT_LT(result->summary.cost, 0.9 * result->summary.initial_cost);
    // A ten times longer search with another seed finds at most ~1 % more.
    AtspOptions longer = options;
    longer.seed = seed + 100;
    longer.max_stalled_iterations = 10 * options.max_stalled_iterations;
    absl::StatusOr<AtspResult> reference = SolveAtsp(c, longer);
    EXPECT_LE(result->summary.cost, 1.01 * reference->summary.cost) << seed;
  }
}

// The local search's own bookkeeping: after every descent and kick the tour
// is a permutation and the cost it tracks move by move is the tour's cost,
// for each move family alone and all together.
TEST(AtspLocalSearchTest, TrackedCostMatchesTheTour) {
  for (int moves_mask = 1; moves_mask < 8; ++moves_mask) {
    internal::LocalSearchMoves moves;
    moves.segment_swap = moves_mask & 1;
    moves.or_opt = moves_mask & 2;
    moves.two_opt = moves_mask & 4;
    for (RandomCostKind kind :
         {RandomCostKind::kUniform, RandomCostKind::kFewValues, RandomCostKind::kMetricPlusSkew}) {
      for (int n : {4, 5, 7, 12, 31, 64}) {
        const internal::CostMatrix c(RandomCostMatrix(n, kind, 17 * n + moves_mask), n % 2 == 0);
        const internal::NeighbourLists nb = internal::BuildNeighbourLists(c, 8);
        internal::LocalSearch search(c, nb, moves, 1e-9);
        search.SetTour(internal::NearestNeighbourTour(c));
        search.ActivateAll();
        const StopCondition never;
        internal::StopPoller poller(never, absl::InfiniteFuture());
        internal::SplitMix64 rng(n);
        double previous = search.Cost();
        for (int round = 0; round < 30; ++round) {
          ASSERT_TRUE(search.Descend(&poller));
          std::vector<int> sorted = search.tour();
          std::sort(sorted.begin(), sorted.end());
          for (int i = 0; i < n; ++i) ASSERT_EQ(sorted[i], i);
          ASSERT_NEAR(search.Cost(), c.TourCost(search.tour()), 1e-6) << n << " " << moves_mask;
          if (round == 0) {
            EXPECT_LE(search.Cost(), previous + 1e-9);
          }
          const int max_segment = std::max(1, (n - 1) / 2);
          search.SwapSegments(static_cast<int>(rng.Uniform(n)), 1 + static_cast<int>(rng.Uniform(max_segment)),
                              1 + static_cast<int>(rng.Uniform(max_segment)), /*reverse=*/round % 2 == 1);
          ASSERT_NEAR(search.Cost(), c.TourCost(search.tour()), 1e-6);
          previous = search.Cost();
        }
      }
    }
  }
}

// Every TSPLIB instance beside the repository: within 1 % of its optimum.
TEST(AtspTsplibTest, WithinOnePercentOfTheOptimum) {
  const std::string dir = PREDRECON_TSPLIB_DIR;
  if (!std::filesystem::exists(dir + "/OPTIMA.txt")) GTEST_SKIP() << "no TSPLIB data in " << dir;
  absl::StatusOr<std::map<std::string, double>> optima = ReadTsplibOptima(dir + "/OPTIMA.txt");
  ASSERT_TRUE(optima.ok()) << optima.status();
  int checked = 0;
  for (const auto& entry : std::filesystem::directory_iterator(dir)) {
    if (entry.path().extension() != ".atsp") continue;
    const std::string name = entry.path().stem().string();
    absl::StatusOr<TsplibInstance> instance = ReadTsplibAtsp(entry.path().string());
    ASSERT_TRUE(instance.ok()) << instance.status();
    ASSERT_TRUE(optima->count(name)) << "no optimum for " << name;
    const double optimum = optima->at(name);
    // The benchmark's settings (100 ms budget), with the budget lifted so
    // that the result does not depend on the machine's speed.
    AtspOptions options;
    options.time_budget = absl::InfiniteDuration();
    options.max_stalled_iterations = 10000;
    absl::StatusOr<AtspResult> result = SolveAtsp(instance->costs, options);
    ASSERT_TRUE(result.ok()) << result.status();
    ExpectValidOrder(instance->costs, *result, AtspForm::kClosedTour);
    EXPECT_GE(result->summary.cost, optimum - 1e-9) << name;
    EXPECT_LE(result->summary.cost, 1.01 * optimum) << name << ": " << result->summary.cost << " vs " << optimum;
    ++checked;
  }
  EXPECT_GT(checked, 0);
}

TEST(AtspTsplibTest, HeldKarpSolvesBr17) {
  const std::string path = std::string(PREDRECON_TSPLIB_DIR) + "/br17.atsp";
  if (!std::filesystem::exists(path)) GTEST_SKIP() << "no " << path;
  absl::StatusOr<TsplibInstance> instance = ReadTsplibAtsp(path);
  ASSERT_TRUE(instance.ok()) << instance.status();
  absl::StatusOr<AtspResult> exact = SolveAtspExact(instance->costs, AtspForm::kClosedTour);
  ASSERT_TRUE(exact.ok()) << exact.status();
  EXPECT_EQ(exact->summary.cost, 39.0);
}

}  // namespace
}  // namespace predrecon::planner
