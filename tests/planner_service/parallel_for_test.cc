// ParallelFor (planner_service/internal/parallel_for.h): every index runs
// exactly once whatever the thread count, on more than one thread when asked,
// and nested and concurrent calls on the shared pool finish.
#include "planner_service/internal/parallel_for.h"

#include <gtest/gtest.h>

#include <atomic>
#include <chrono>
#include <mutex>
#include <set>
#include <thread>
#include <vector>

namespace predrecon::planner::internal {
namespace {

TEST(ParallelForTest, EveryIndexRunsOnceWhateverTheThreadCount) {
  for (int threads : {0, 1, 2, 3, 8}) {
    for (int n : {0, 1, 2, 7, 100, 1000}) {
      std::vector<std::atomic<int>> runs(static_cast<std::size_t>(n));
      ParallelFor(n, threads, [&](int i) { runs[static_cast<std::size_t>(i)].fetch_add(1); });
      for (int i = 0; i < n; ++i)
        ASSERT_EQ(runs[static_cast<std::size_t>(i)].load(), 1) << "threads " << threads << ", n " << n << ", index " << i;
    }
  }
}

TEST(ParallelForTest, WorkIsSharedWithPoolWorkers) {
  // Each index waits until two threads have taken one (10 s at most), so the
  // caller alone cannot finish them all before a worker joins, however
  // loaded the machine.
  std::mutex mu;
  std::set<std::thread::id> ids;
  const auto deadline = std::chrono::steady_clock::now() + std::chrono::seconds(10);
  ParallelFor(20, 2, [&](int) {
    {
      std::lock_guard<std::mutex> lock(mu);
      ids.insert(std::this_thread::get_id());
    }
    while (std::chrono::steady_clock::now() < deadline) {
      {
        std::lock_guard<std::mutex> lock(mu);
        if (ids.size() >= 2) break;
      }
      std::this_thread::sleep_for(std::chrono::milliseconds(1));
    }
  });
  EXPECT_EQ(ids.size(), 2u);
  EXPECT_EQ(ids.count(std::this_thread::get_id()), 1u);
}

TEST(ParallelForTest, NestedAndConcurrentCallsFinishWithEveryIndexOnce) {
  constexpr int kCallers = 4, kOuter = 16, kInner = 50;
  std::vector<std::atomic<int>> runs(kCallers * kOuter * kInner);
  std::vector<std::thread> callers;
  for (int c = 0; c < kCallers; ++c)
    callers.emplace_back([&, c] {
      ParallelFor(kOuter, 3, [&](int o) {
        ParallelFor(kInner, 2, [&](int i) { runs[static_cast<std::size_t>((c * kOuter + o) * kInner + i)].fetch_add(1); });
      });
    });
  for (std::thread& t : callers) t.join();
  for (std::size_t k = 0; k < runs.size(); ++k) ASSERT_EQ(runs[k].load(), 1) << "index " << k;
}

TEST(ParallelForTest, ResultsWrittenPerIndexAreTheSameWithOneOrManyThreads) {
  const auto run = [](int threads) {
    std::vector<double> out(500);
    ParallelFor(static_cast<int>(out.size()), threads, [&](int i) {
      double x = i;
      for (int k = 0; k < 100; ++k) x = x * 0.5 + 1.0 / (1.0 + k + i);
      out[static_cast<std::size_t>(i)] = x;
    });
    return out;
  };
  const std::vector<double> one = run(1);
  EXPECT_EQ(run(2), one);
  EXPECT_EQ(run(6), one);
}

}  // namespace
}  // namespace predrecon::planner::internal
