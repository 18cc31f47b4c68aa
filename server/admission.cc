#include "server/admission.h"

#include <algorithm>
#include <utility>

#include "absl/strings/str_cat.h"

namespace predrecon {

absl::Status AdmissionLimits::Validate() const {
  if (max_inflight < 0) return absl::InvalidArgumentError("max_inflight: must be >= 0 (0: admission control off)");
  if (max_queue < 0) return absl::InvalidArgumentError("max_queue: must be >= 0");
  if (max_per_drone < 1) return absl::InvalidArgumentError("max_per_drone: must be >= 1");
  if (max_queue_wait < absl::ZeroDuration()) return absl::InvalidArgumentError("max_queue_wait: must be >= 0");
  if (retry_after < absl::ZeroDuration()) return absl::InvalidArgumentError("retry_after: must be >= 0");
  return absl::OkStatus();
}

const char* AdmissionRefusalName(AdmissionRefusal refusal) {
  switch (refusal) {
    case AdmissionRefusal::kQueueFull:
      return "queue_full";
    case AdmissionRefusal::kDroneLimit:
      return "drone_limit";
    case AdmissionRefusal::kQueueTimeout:
      return "queue_timeout";
  }
  return "unknown";
}

AdmissionController::Ticket& AdmissionController::Ticket::operator=(Ticket&& other) noexcept {
  if (this != &other) {
    Release();
    controller_ = std::exchange(other.controller_, nullptr);
    drone_id_ = std::move(other.drone_id_);
  }
  return *this;
}

void AdmissionController::Ticket::Release() {
  if (controller_ == nullptr) return;
  std::exchange(controller_, nullptr)->ReleaseSlot(drone_id_);
}

AdmissionController::AdmissionController(std::string service, AdmissionLimits limits, AdmissionObserver observer)
    : service_(std::move(service)), limits_(limits), observer_(std::move(observer)) {
  absl::MutexLock lock(&mu_);
  Notify();
}

AdmissionController::~AdmissionController() = default;

int64_t AdmissionController::running() const {
  absl::MutexLock lock(&mu_);
  return running_;
}

int64_t AdmissionController::queued() const {
  absl::MutexLock lock(&mu_);
  return static_cast<int64_t>(queue_.size());
}

void AdmissionController::Notify() {
  if (observer_.on_change) observer_.on_change(running_, static_cast<int64_t>(queue_.size()));
}

absl::Status AdmissionController::Refuse(AdmissionRefusal refusal, const std::string& why) {
  if (observer_.on_refused) observer_.on_refused(refusal);
  return absl::ResourceExhaustedError(absl::StrCat(service_, " overloaded: ", why, "; retry after ",
                                                   absl::ToInt64Milliseconds(limits_.retry_after), " ms"));
}

absl::StatusOr<AdmissionController::Ticket> AdmissionController::Admit(const std::string& drone_id,
                                                                       const StopCondition& stop,
                                                                       absl::Duration poll) {
  if (!limits_.enabled()) return Ticket();
  absl::MutexLock lock(&mu_);
  DroneCount& mine = drones_[drone_id];
  auto forget_if_idle = [&] {
    if (mine.held == 0) drones_.erase(drone_id);
  };
  if (mine.held >= limits_.max_per_drone) {
    forget_if_idle();
    return Refuse(AdmissionRefusal::kDroneLimit,
                  absl::StrCat("drone \"", drone_id, "\" already has ", limits_.max_per_drone,
                               " calls running or queued (max_per_drone=", limits_.max_per_drone, ")"));
  }
  if (running_ < limits_.max_inflight && queue_.empty()) {
    ++running_;
    ++mine.held;
    Notify();
    return Ticket(this, drone_id);
  }
  if (mine.queued >= 1) {
    return Refuse(AdmissionRefusal::kDroneLimit,
                  absl::StrCat("drone \"", drone_id, "\" already has a call queued (one queued call per drone)"));
  }
  if (static_cast<int>(queue_.size()) >= limits_.max_queue) {
    forget_if_idle();
    return Refuse(AdmissionRefusal::kQueueFull,
                  absl::StrCat(limits_.max_inflight, " calls running (max_inflight=", limits_.max_inflight, ") and ",
                               queue_.size(), " queued (max_queue=", limits_.max_queue, ")"));
  }

  Waiter waiter{drone_id};
  const auto position = queue_.insert(queue_.end(), &waiter);
  ++mine.held;
  ++mine.queued;
  Notify();
  const absl::Time give_up = absl::Now() + limits_.max_queue_wait;
  absl::Status refused;
  while (!waiter.admitted) {
    const absl::Time now = absl::Now();
    if (stop.Cancelled()) {
      refused = absl::CancelledError(absl::StrCat(service_, ": cancelled by the caller while queued"));
      break;
    }
    if (stop.HasDeadline() && now >= stop.deadline()) {
      refused = absl::DeadlineExceededError(absl::StrCat(service_, ": the deadline passed while queued"));
      break;
    }
    if (now >= give_up) {
      refused = Refuse(AdmissionRefusal::kQueueTimeout,
                       absl::StrCat("queued for ", absl::ToInt64Milliseconds(limits_.max_queue_wait),
                                    " ms without a free slot (max_queue_wait=",
                                    absl::ToInt64Milliseconds(limits_.max_queue_wait), " ms)"));
      break;
    }
    cv_.WaitWithDeadline(&mu_, std::min({now + poll, give_up, stop.deadline()}));
  }
  // `mine` is still this drone's entry: map references stay valid, and this
  // call's own count keeps the entry.
  if (waiter.admitted) return Ticket(this, drone_id);  // Dispatch took it out of the queue
  queue_.erase(position);
  --mine.queued;
  if (--mine.held == 0) drones_.erase(drone_id);
  Notify();
  return refused;
}

void AdmissionController::ReleaseSlot(const std::string& drone_id) {
  absl::MutexLock lock(&mu_);
  --running_;
  auto it = drones_.find(drone_id);
  if (it != drones_.end() && --it->second.held == 0) drones_.erase(it);
  Dispatch();
  Notify();
}

void AdmissionController::Dispatch() {
  bool any = false;
  while (running_ < limits_.max_inflight && !queue_.empty()) {
    Waiter* next = queue_.front();
    queue_.pop_front();
    next->admitted = true;
    --drones_[next->drone_id].queued;
    ++running_;
    any = true;
  }
  if (any) cv_.SignalAll();
}

}  // namespace predrecon
