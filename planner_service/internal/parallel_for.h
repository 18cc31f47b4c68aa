// ParallelFor: runs f(0) .. f(n - 1) on up to `threads` threads (the
// caller's among them), handing out indices one at a time (planner
// internals). With threads <= 1 or n <= 1 it is a plain loop. `f` must be
// safe to call concurrently for different indices; results that depend on
// the index only (written to their own slot) come out the same whatever the
// thread count.
//
// The helpers come from one process-wide pool of workers (parallel_for.cc),
// started on first use and kept: a worker that finishes a job stays awake a
// few milliseconds for the next one before it sleeps. One plan calls
// ParallelFor a few times with short single-threaded stages in between; a
// thread started per call, or a worker asleep, begins only when its core
// wakes, which in flight (a virtual machine's idle core) took 1 ms at the
// median and 3.5 ms at p90, against 0.1 ms when the core was busy a moment
// before. A caller never waits for a worker to become free: the workers that
// are idle join its job, and it does the rest itself (so nested and
// concurrent calls are safe and cannot deadlock).
#pragma once

#include <algorithm>

#include "absl/functional/function_ref.h"

namespace predrecon::planner::internal {

// body(0) .. body(n - 1) with up to threads - 1 pool workers beside the caller.
void ParallelForImpl(int n, int threads, absl::FunctionRef<void(int)> body);

template <typename F>
void ParallelFor(int n, int threads, F&& f) {
  if (std::min(threads, n) <= 1) {
    for (int i = 0; i < n; ++i) f(i);
    return;
  }
  ParallelForImpl(n, threads, absl::FunctionRef<void(int)>(f));
}

}  // namespace predrecon::planner::internal
