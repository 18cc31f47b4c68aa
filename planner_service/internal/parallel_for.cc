#include "planner_service/internal/parallel_for.h"

#include <atomic>
#include <chrono>
#include <condition_variable>
#include <cstdint>
#include <deque>
#include <mutex>
#include <thread>

namespace predrecon::planner::internal {
namespace {

// Workers the pool may start (they are started as callers ask for them).
constexpr int kMaxWorkers = 31;
// How long a worker stays awake for the next job after one ends: longer than
// the single-threaded stages between one plan's parallel ones (the ATSP's
// 5-10 ms excepted), short enough to cost little when no job follows.
constexpr std::chrono::microseconds kAwake(3000);

// One ParallelFor call; lives on the caller's stack until its helpers are done.
struct Job {
  Job(int n, absl::FunctionRef<void(int)> body) : n(n), body(body) {}
  void Run() {
    for (int i = next.fetch_add(1, std::memory_order_relaxed); i < n; i = next.fetch_add(1, std::memory_order_relaxed))
      body(i);
  }
  const int n;
  const absl::FunctionRef<void(int)> body;
  std::atomic<int> next{0};
  // Guarded by Pool::mu_.
  int wanted = 0;    // helpers it may still take
  int joined = 0;    // helpers that took it
  int finished = 0;  // helpers done with it
};

class Pool {
 public:
  // Never destroyed: the workers sleep in it until the process ends.
  static Pool& Get() {
    static Pool* const pool = new Pool();
    return *pool;
  }

  void Run(int n, int helpers, absl::FunctionRef<void(int)> body) {
    Job job(n, body);
    {
      std::lock_guard<std::mutex> lock(mu_);
      Start(helpers);
      job.wanted = std::min(helpers, available_);
      if (job.wanted > 0) {
        open_.push_back(&job);
        posted_.fetch_add(1, std::memory_order_release);
        if (sleeping_ > 0) wake_.notify_all();
      }
    }
    job.Run();
    std::unique_lock<std::mutex> lock(mu_);
    if (job.wanted > 0) {  // no helper joins from now on
      for (auto it = open_.begin(); it != open_.end(); ++it)
        if (*it == &job) {
          open_.erase(it);
          break;
        }
      job.wanted = 0;
    }
    done_.wait(lock, [&] { return job.finished == job.joined; });
  }

 private:
  // Starts workers until `helpers` are available (or kMaxWorkers run).
  void Start(int helpers) {
    for (int w = available_; w < helpers && workers_ < kMaxWorkers; ++w) {
      std::thread(&Pool::Work, this).detach();
      ++workers_;
      ++available_;
    }
  }

  void Work() {
    std::unique_lock<std::mutex> lock(mu_);
    while (true) {
      if (open_.empty()) {
        // Awake a while (without the lock) for a job posted after `seen`.
        const uint64_t seen = posted_.load(std::memory_order_relaxed);
        lock.unlock();
        const auto until = std::chrono::steady_clock::now() + kAwake;
        while (posted_.load(std::memory_order_acquire) == seen && std::chrono::steady_clock::now() < until)
          std::this_thread::yield();
        lock.lock();
        ++sleeping_;
        wake_.wait(lock, [&] { return !open_.empty(); });
        --sleeping_;
      }
      Job* job = open_.front();
      ++job->joined;
      if (--job->wanted == 0) open_.pop_front();
      --available_;
      lock.unlock();
      job->Run();
      lock.lock();
      ++available_;
      // The caller may return once the count is reached: `job` is not
      // touched after the lock is released.
      if (++job->finished == job->joined) done_.notify_all();
    }
  }

  std::mutex mu_;
  std::condition_variable wake_;  // a job was posted (for sleeping workers)
  std::condition_variable done_;  // a helper finished its part of a job
  std::deque<Job*> open_;         // jobs that still take helpers, oldest first
  std::atomic<uint64_t> posted_{0};
  int workers_ = 0;    // started
  int available_ = 0;  // started and not in a job
  int sleeping_ = 0;   // waiting on wake_
};

}  // namespace

void ParallelForImpl(int n, int threads, absl::FunctionRef<void(int)> body) {
  const int helpers = std::min(threads, n) - 1;
  if (helpers <= 0) {
    for (int i = 0; i < n; ++i) body(i);
    return;
  }
  Pool::Get().Run(n, helpers, body);
}

}  // namespace predrecon::planner::internal
