// ParallelFor: runs f(0) .. f(n - 1) on up to `threads` threads (the
// caller's among them), handing out indices one at a time (planner
// internals). With threads <= 1 or n <= 1 it is a plain loop. `f` must be
// safe to call concurrently for different indices; results that depend on
// the index only (written to their own slot) come out the same whatever the
// thread count.
#pragma once

#include <algorithm>
#include <atomic>
#include <thread>
#include <vector>

namespace predrecon::planner::internal {

template <typename F>
void ParallelFor(int n, int threads, F&& f) {
  threads = std::min(threads, n);
  if (threads <= 1) {
    for (int i = 0; i < n; ++i) f(i);
    return;
  }
  std::atomic<int> next{0};
  auto work = [&] {
    for (int i = next.fetch_add(1, std::memory_order_relaxed); i < n; i = next.fetch_add(1, std::memory_order_relaxed))
      f(i);
  };
  std::vector<std::thread> helpers;
  helpers.reserve(threads - 1);
  for (int t = 1; t < threads; ++t) helpers.emplace_back(work);
  work();
  for (std::thread& h : helpers) h.join();
}

}  // namespace predrecon::planner::internal
