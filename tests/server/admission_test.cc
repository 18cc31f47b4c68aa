// Admission control's logic (server/admission.h), without gRPC: the limits,
// fairness between drones, FIFO order, the wait bound, deadlines and
// cancellation while queued, and what it reports.
#include "server/admission.h"

#include <atomic>
#include <future>
#include <map>
#include <mutex>
#include <thread>
#include <vector>

#include <gmock/gmock.h>
#include <gtest/gtest.h>

namespace predrecon {
namespace {

using ::testing::HasSubstr;

AdmissionLimits Limits(int inflight, int queue, int per_drone) {
  AdmissionLimits l;
  l.max_inflight = inflight;
  l.max_queue = queue;
  l.max_per_drone = per_drone;
  l.max_queue_wait = absl::Seconds(30);
  l.retry_after = absl::Milliseconds(250);
  return l;
}

// Polls until `pred` holds (at most 5 s).
template <typename Pred>
bool Eventually(Pred pred) {
  const absl::Time end = absl::Now() + absl::Seconds(5);
  while (absl::Now() < end) {
    if (pred()) return true;
    absl::SleepFor(absl::Milliseconds(1));
  }
  return pred();
}

// Admit in a thread; the future holds the status (the ticket is released at
// once when `hold` is null, else moved into *hold).
std::future<absl::Status> AdmitAsync(AdmissionController& c, std::string drone, StopCondition stop = {},
                                     AdmissionController::Ticket* hold = nullptr) {
  return std::async(std::launch::async, [&c, drone, stop, hold]() -> absl::Status {
    auto t = c.Admit(drone, stop);
    if (!t.ok()) return t.status();
    if (hold != nullptr) *hold = std::move(*t);
    return absl::OkStatus();
  });
}

bool Ready(std::future<absl::Status>& f, absl::Duration within = absl::ZeroDuration()) {
  return f.wait_for(absl::ToChronoMilliseconds(within)) == std::future_status::ready;
}

TEST(AdmissionControllerTest, AdmitsUpToTheLimitQueuesThenRefusesFast) {
  AdmissionController c("Planner/Plan", Limits(2, 1, 2));
  auto a = c.Admit("a", {});
  auto b = c.Admit("b", {});
  ASSERT_TRUE(a.ok() && b.ok());
  EXPECT_EQ(c.running(), 2);

  AdmissionController::Ticket held;
  auto queued = AdmitAsync(c, "c", {}, &held);
  ASSERT_TRUE(Eventually([&] { return c.queued() == 1; }));
  EXPECT_FALSE(Ready(queued, absl::Milliseconds(20)));  // waits: no slot

  const absl::Time t0 = absl::Now();
  auto refused = c.Admit("d", {});
  EXPECT_LT(absl::Now() - t0, absl::Milliseconds(250));  // no wait (a few us; room for a loaded machine)
  ASSERT_EQ(refused.status().code(), absl::StatusCode::kResourceExhausted);
  EXPECT_THAT(refused.status().message(), HasSubstr("Planner/Plan overloaded"));
  EXPECT_THAT(refused.status().message(), HasSubstr("max_queue=1"));
  EXPECT_THAT(refused.status().message(), HasSubstr("retry after 250 ms"));

  a->Release();  // frees a slot: the queued call gets it
  ASSERT_TRUE(Ready(queued, absl::Seconds(5)));
  EXPECT_TRUE(queued.get().ok());
  EXPECT_TRUE(held.holds_slot());
  EXPECT_EQ(c.running(), 2);
  EXPECT_EQ(c.queued(), 0);
  held.Release();
  b->Release();
  EXPECT_EQ(c.running(), 0);
}

TEST(AdmissionControllerTest, OneDroneCannotTakeMoreThanItsShare) {
  AdmissionController c("Planner/Plan", Limits(4, 4, 2));
  auto a1 = c.Admit("a", {});
  auto a2 = c.Admit("a", {});
  ASSERT_TRUE(a1.ok() && a2.ok());
  // Free slots, but drone a holds its two.
  auto a3 = c.Admit("a", {});
  ASSERT_EQ(a3.status().code(), absl::StatusCode::kResourceExhausted);
  EXPECT_THAT(a3.status().message(), HasSubstr("drone \"a\""));
  EXPECT_THAT(a3.status().message(), HasSubstr("max_per_drone=2"));
  auto b = c.Admit("b", {});
  EXPECT_TRUE(b.ok());
  a1->Release();
  EXPECT_TRUE(c.Admit("a", {}).ok());  // its share is free again
}

TEST(AdmissionControllerTest, ADroneWithACallQueuedIsRefusedBeforeTheQueueFills) {
  AdmissionController c("Planner/Plan", Limits(1, 4, 3));
  auto running = c.Admit("x", {});
  ASSERT_TRUE(running.ok());
  auto b1 = AdmitAsync(c, "b");
  ASSERT_TRUE(Eventually([&] { return c.queued() == 1; }));
  // Room in the queue and in b's share (3), but b already waits there.
  auto b2 = c.Admit("b", {});
  ASSERT_EQ(b2.status().code(), absl::StatusCode::kResourceExhausted);
  EXPECT_THAT(b2.status().message(), HasSubstr("already has a call queued"));
  // Another drone still queues.
  auto c1 = AdmitAsync(c, "c");
  ASSERT_TRUE(Eventually([&] { return c.queued() == 2; }));
  running->Release();
  ASSERT_TRUE(Ready(b1, absl::Seconds(5)));
  EXPECT_TRUE(b1.get().ok());
  ASSERT_TRUE(Ready(c1, absl::Seconds(5)));
  EXPECT_TRUE(c1.get().ok());
  EXPECT_EQ(c.running(), 0);
  EXPECT_EQ(c.queued(), 0);
}

TEST(AdmissionControllerTest, QueuedCallsAreAdmittedInArrivalOrder) {
  AdmissionController c("Planner/Plan", Limits(1, 8, 1));
  auto holder = c.Admit("holder", {});
  ASSERT_TRUE(holder.ok());
  std::mutex mu;
  std::vector<int> order;
  std::vector<std::thread> threads;
  for (int i = 0; i < 6; ++i) {
    threads.emplace_back([&, i] {
      auto t = c.Admit("drone-" + std::to_string(i), {});
      ASSERT_TRUE(t.ok()) << t.status();
      std::lock_guard<std::mutex> lock(mu);
      order.push_back(i);
    });  // the ticket is released as the thread ends: the next one goes
    ASSERT_TRUE(Eventually([&] { return c.queued() == i + 1; }));  // queued before the next arrives
  }
  holder->Release();
  for (std::thread& t : threads) t.join();
  EXPECT_EQ(order, (std::vector<int>{0, 1, 2, 3, 4, 5}));
  EXPECT_EQ(c.running(), 0);
}

TEST(AdmissionControllerTest, DeadlineWhileQueuedIsDeadlineExceededAndLeavesTheQueue) {
  AdmissionController c("Planner/Plan", Limits(1, 4, 1));
  auto holder = c.Admit("x", {});
  ASSERT_TRUE(holder.ok());
  const absl::Time t0 = absl::Now();
  auto late = c.Admit("a", StopCondition(t0 + absl::Milliseconds(60)));
  const absl::Duration waited = absl::Now() - t0;
  ASSERT_EQ(late.status().code(), absl::StatusCode::kDeadlineExceeded);
  EXPECT_THAT(late.status().message(), HasSubstr("while queued"));
  EXPECT_GE(waited, absl::Milliseconds(55));
  EXPECT_LT(waited, absl::Seconds(2));
  EXPECT_EQ(c.queued(), 0);
  // Gone from the queue: the freed slot is not handed to it, and drone a's
  // share (1) is not held by it.
  holder->Release();
  EXPECT_EQ(c.running(), 0);
  auto a = c.Admit("a", {});
  EXPECT_TRUE(a.ok()) << a.status();
}

TEST(AdmissionControllerTest, ACancelledCallLeavesTheQueue) {
  AdmissionController c("Planner/Plan", Limits(1, 4, 2));
  auto holder = c.Admit("x", {});
  ASSERT_TRUE(holder.ok());
  std::atomic<bool> cancelled{false};
  auto waiting = AdmitAsync(c, "a", StopCondition(absl::InfiniteFuture(), [&] { return cancelled.load(); }));
  auto behind = AdmitAsync(c, "b");
  ASSERT_TRUE(Eventually([&] { return c.queued() == 2; }));
  cancelled = true;
  ASSERT_TRUE(Ready(waiting, absl::Seconds(1)));
  const absl::Status s = waiting.get();
  EXPECT_EQ(s.code(), absl::StatusCode::kCancelled) << s;
  EXPECT_EQ(c.queued(), 1);
  // The slot goes to the call behind it.
  holder->Release();
  ASSERT_TRUE(Ready(behind, absl::Seconds(5)));
  EXPECT_TRUE(behind.get().ok());
  EXPECT_EQ(c.running(), 0);
}

TEST(AdmissionControllerTest, TheWaitIsBoundedAndReportedByReason) {
  AdmissionLimits l = Limits(1, 1, 1);
  l.max_queue_wait = absl::Milliseconds(50);
  std::map<std::string, int> refused;
  std::vector<std::pair<int64_t, int64_t>> states;
  AdmissionObserver observer;
  observer.on_refused = [&](AdmissionRefusal r) { ++refused[AdmissionRefusalName(r)]; };
  observer.on_change = [&](int64_t running, int64_t queued) { states.emplace_back(running, queued); };
  AdmissionController c("Planner/Plan", l, observer);
  auto holder = c.Admit("x", {});
  ASSERT_TRUE(holder.ok());
  EXPECT_EQ(c.Admit("x", {}).status().code(), absl::StatusCode::kResourceExhausted);  // drone_limit
  auto timed_out = AdmitAsync(c, "a");
  ASSERT_TRUE(Eventually([&] { return c.queued() == 1; }));
  EXPECT_EQ(c.Admit("b", {}).status().code(), absl::StatusCode::kResourceExhausted);  // queue_full
  ASSERT_TRUE(Ready(timed_out, absl::Seconds(2)));
  const absl::Status s = timed_out.get();
  EXPECT_EQ(s.code(), absl::StatusCode::kResourceExhausted) << s;
  EXPECT_THAT(s.message(), HasSubstr("max_queue_wait=50 ms"));
  EXPECT_EQ(refused, (std::map<std::string, int>{{"drone_limit", 1}, {"queue_full", 1}, {"queue_timeout", 1}}));
  holder->Release();
  // Start (0,0), x runs (1,0), a queues (1,1), a leaves (1,0), x done (0,0).
  EXPECT_EQ(states, (std::vector<std::pair<int64_t, int64_t>>{{0, 0}, {1, 0}, {1, 1}, {1, 0}, {0, 0}}));
}

TEST(AdmissionControllerTest, NoQueueRefusesWhenFullAndOffAdmitsEverything) {
  AdmissionController none("Predict", Limits(1, 0, 2));
  auto first = none.Admit("a", {});
  ASSERT_TRUE(first.ok());
  EXPECT_EQ(none.Admit("b", {}).status().code(), absl::StatusCode::kResourceExhausted);

  AdmissionController off("Predict", Limits(0, 0, 1));
  std::vector<AdmissionController::Ticket> tickets;
  for (int i = 0; i < 20; ++i) {
    auto t = off.Admit("a", {});
    ASSERT_TRUE(t.ok());
    tickets.push_back(std::move(*t));
  }
  EXPECT_EQ(off.running(), 0);
}

TEST(AdmissionControllerTest, AMovedTicketReleasesOnce) {
  AdmissionController c("Planner/Plan", Limits(2, 0, 2));
  {
    auto t = c.Admit("a", {});
    ASSERT_TRUE(t.ok());
    AdmissionController::Ticket moved = std::move(*t);
    AdmissionController::Ticket again;
    again = std::move(moved);
    EXPECT_FALSE(moved.holds_slot());
    EXPECT_TRUE(again.holds_slot());
    EXPECT_EQ(c.running(), 1);
  }
  EXPECT_EQ(c.running(), 0);
}

TEST(AdmissionControllerTest, ValidateNamesTheField) {
  AdmissionLimits l;
  EXPECT_TRUE(l.Validate().ok());
  l.max_inflight = -1;
  EXPECT_THAT(std::string(l.Validate().message()), HasSubstr("max_inflight"));
  l = {};
  l.max_queue = -1;
  EXPECT_THAT(std::string(l.Validate().message()), HasSubstr("max_queue"));
  l = {};
  l.max_per_drone = 0;
  EXPECT_THAT(std::string(l.Validate().message()), HasSubstr("max_per_drone"));
  l = {};
  l.retry_after = absl::Milliseconds(-1);
  EXPECT_THAT(std::string(l.Validate().message()), HasSubstr("retry_after"));
}

}  // namespace
}  // namespace predrecon
