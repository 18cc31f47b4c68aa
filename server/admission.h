// Admission control for one service (issue 14, item 2): past capacity the
// server sheds calls instead of queueing them without bound.
//
// Per service, at most `max_inflight` calls run at once; the next ones wait
// in a FIFO queue of at most `max_queue` calls, each for at most
// `max_queue_wait`. Between drones: one drone_id holds at most
// `max_per_drone` calls of the service (running and queued together), and at
// most one of them waiting in the queue, so one drone cannot fill the queue
// and starve the others. A refused call gets RESOURCE_EXHAUSTED at once
// (queue full, drone over its share) or when its wait runs out, with a
// message naming the limit and the retry hint (`retry_after`); a call whose
// deadline passes while it waits gets DEADLINE_EXCEEDED, a cancelled one
// CANCELLED, and both leave the queue.
//
// No gRPC here (the adapter is admission_service.h), so the logic is
// unit-tested directly.
//
// Thread-safety: every method may be called from any thread; a Ticket may be
// released on any thread.
#pragma once

#include <cstdint>
#include <functional>
#include <list>
#include <map>
#include <string>

#include "absl/status/status.h"
#include "absl/status/statusor.h"
#include "absl/synchronization/mutex.h"
#include "absl/time/time.h"
#include "core/stop_condition.h"

namespace predrecon {

struct AdmissionLimits {
  // Calls of the service running at once; 0 turns admission control off
  // (every call is admitted at once and nothing is counted).
  int max_inflight = 0;
  // Calls waiting for a slot; 0: none wait, a call that finds no free slot is refused.
  int max_queue = 16;
  // Calls of the service one drone_id may hold, running and queued together.
  int max_per_drone = 2;
  // Longest wait in the queue before a call is refused (RESOURCE_EXHAUSTED).
  absl::Duration max_queue_wait = absl::Seconds(1);
  // The retry hint a refused call carries.
  absl::Duration retry_after = absl::Milliseconds(250);

  bool enabled() const { return max_inflight > 0; }
  // INVALID_ARGUMENT naming the field.
  absl::Status Validate() const;
};

// Why a call was refused; the label value of predrecon_admission_rejected_total.
enum class AdmissionRefusal { kQueueFull, kDroneLimit, kQueueTimeout };
const char* AdmissionRefusalName(AdmissionRefusal refusal);  // "queue_full", "drone_limit", "queue_timeout"

// What the controller reports as it changes (e.g. to RpcMetrics); called
// with the controller's lock held, so they must not call back into it.
struct AdmissionObserver {
  std::function<void(int64_t running, int64_t queued)> on_change;
  std::function<void(AdmissionRefusal)> on_refused;
};

class AdmissionController {
 public:
  // A slot held by an admitted call; released when destroyed (or Release).
  class Ticket {
   public:
    Ticket() = default;
    Ticket(Ticket&& other) noexcept { *this = std::move(other); }
    Ticket& operator=(Ticket&& other) noexcept;
    ~Ticket() { Release(); }
    void Release();
    bool holds_slot() const { return controller_ != nullptr; }

   private:
    friend class AdmissionController;
    Ticket(AdmissionController* controller, std::string drone_id)
        : controller_(controller), drone_id_(std::move(drone_id)) {}
    AdmissionController* controller_ = nullptr;
    std::string drone_id_;
  };

  // `service` names the service in messages ("Planner.Plan").
  AdmissionController(std::string service, AdmissionLimits limits, AdmissionObserver observer = {});
  ~AdmissionController();
  AdmissionController(const AdmissionController&) = delete;
  AdmissionController& operator=(const AdmissionController&) = delete;

  // Admits the call, waiting in the queue if needed. RESOURCE_EXHAUSTED
  // (refused; retry after limits().retry_after), DEADLINE_EXCEEDED or
  // CANCELLED (from `stop`, while queued). `stop`'s cancellation is polled
  // every `poll` while waiting.
  absl::StatusOr<Ticket> Admit(const std::string& drone_id, const StopCondition& stop,
                               absl::Duration poll = absl::Milliseconds(10));

  const AdmissionLimits& limits() const { return limits_; }
  int64_t running() const;
  int64_t queued() const;

 private:
  struct Waiter {
    std::string drone_id;
    bool admitted = false;
  };
  void ReleaseSlot(const std::string& drone_id);
  void Dispatch() ABSL_EXCLUSIVE_LOCKS_REQUIRED(mu_);
  void Notify() ABSL_EXCLUSIVE_LOCKS_REQUIRED(mu_);
  absl::Status Refuse(AdmissionRefusal refusal, const std::string& why) ABSL_EXCLUSIVE_LOCKS_REQUIRED(mu_);

  const std::string service_;
  const AdmissionLimits limits_;
  const AdmissionObserver observer_;
  mutable absl::Mutex mu_;
  absl::CondVar cv_;
  int64_t running_ ABSL_GUARDED_BY(mu_) = 0;
  std::list<Waiter*> queue_ ABSL_GUARDED_BY(mu_);  // FIFO, front is next
  struct DroneCount {
    int held = 0;    // running + queued
    int queued = 0;
  };
  std::map<std::string, DroneCount> drones_ ABSL_GUARDED_BY(mu_);
};

}  // namespace predrecon
