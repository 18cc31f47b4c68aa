// predrecon-loadtest's workload (issue 14): the Plan and Predict requests of
// recorded missions, held serialised once, and the schedule that hands them to
// N virtual drones: at the mission's cadence (the recorded timestamps), at a
// fixed total rate (both open loop), or as fast as a fixed number of calls in
// flight allows (closed loop). No gRPC here: the runner (runner.h) sends.
//
// Each virtual drone plans as itself: every send carries the drone's own
// drone_id and a fresh request_id, appended to the recorded request's bytes
// (IdentitySuffix), so a multi-megabyte map snapshot is serialised once and
// never copied per send.
//
// Times are seconds from the start of the run (the schedule's clock).
// Thread-safety: a Schedule is used by one thread; Recordings are immutable
// once loaded and may be shared.
#pragma once

#include <cstdint>
#include <optional>
#include <queue>
#include <string>
#include <vector>

#include "absl/status/status.h"
#include "absl/status/statusor.h"

namespace predrecon::loadtest {

enum class Rpc { kPredict = 0, kPlan = 1 };
constexpr int kRpcCount = 2;
// "Predict", "Plan".
const char* RpcName(Rpc rpc);
// The gRPC method path, e.g. "/predrecon.v1.Planner/Plan".
const char* RpcMethod(Rpc rpc);

// One recorded request, serialised without its drone_id and request_id.
struct RecordedCall {
  Rpc rpc = Rpc::kPlan;
  double time_s = 0;  // mission clock of the request, from the recording's first cycle
  std::string body;   // PlanRequest or PredictRequest bytes, fields 1 and 2 cleared
  // A Plan whose map is a delta (as the flight client sends it): the same
  // request with the whole map, for a planner that lacks the delta's base.
  // Empty otherwise.
  std::string whole_body;
};

struct Recording {
  std::string path;
  std::string scene;
  std::vector<RecordedCall> calls;  // by time; a cycle's Predict before its Plan
  double span_s = 0;                // time of the last call
  double mean_interval_s = 0;       // span / (cycles - 1); 1 s with one cycle
  int64_t cycles = 0;
};

struct WorkloadOptions {
  bool plan = true;
  bool predict = true;          // cycles flown in exploration carry no PredictRequest
  std::size_t max_cycles = 0;   // 0: all
  // > 0: between a cycle and the next, its PredictRequest again every this
  // many seconds of mission time, as the flight client predicts (every 2 s by
  // default) while a recording keeps only the last prediction before each
  // Plan. 0: one Predict per recorded cycle.
  double predict_period_s = 0;
  // Plan requests as recorded: map deltas on the drone's previous answered
  // request, the whole map when the planner lacks the base (as the flight
  // client does). False: the whole map in every request.
  bool snapshot_deltas = true;
};

// Reads a recorded mission (predrecon-fly writes OUT/mission.prmission) with
// ReadRecordedMission. Errors: its errors; FAILED_PRECONDITION when no
// request of the selected RPCs is left. A truncated file keeps the cycles
// before the damage (reported on stderr by the caller through `truncated`).
absl::StatusOr<Recording> LoadRecording(const std::string& path, const WorkloadOptions& options,
                                        absl::Status* truncated = nullptr);

// Protobuf bytes of fields 1 (drone_id) and 2 (request_id), both strings in
// PlanRequest and PredictRequest. Appended to a body with those fields
// cleared, the whole parses as the recorded request carrying these ids.
std::string IdentitySuffix(const std::string& drone_id, const std::string& request_id);

enum class Mode {
  kCadence,  // open loop: each drone replays its recording at the recorded times (scaled by speed)
  kRate,     // open loop: rate_hz sends a second in all, drones in turn
  kClosed,   // closed loop: `concurrency` calls in flight, the next sent when one completes
};
// "cadence", "rate", "closed"; ParseMode returns INVALID_ARGUMENT for others.
const char* ModeName(Mode mode);
absl::StatusOr<Mode> ParseMode(const std::string& name);

struct ScheduleOptions {
  Mode mode = Mode::kCadence;
  int drones = 1;
  double rate_hz = 0;      // kRate: sends a second, all drones together
  double speed = 1.0;      // kCadence: recorded time runs this much faster
  // kCadence: drone d starts d * stagger_s later; < 0: spread the drones
  // evenly over one mean cycle interval (mean_interval_s / speed / drones).
  double stagger_s = -1;
  double duration_s = 0;   // open loop: no send at or after this time; 0: no bound
  int64_t count = 0;       // sends in all; 0: no bound
  std::string drone_prefix = "loadtest-drone-";
  // Checks the fields: INVALID_ARGUMENT naming the one that is wrong (no
  // bound at all, a rate <= 0 in kRate, drones < 1, speed <= 0).
  absl::Status Validate() const;
};

// One send: which drone sends which recorded call when.
struct Send {
  double at_s = 0;         // scheduled time; 0 in closed loop (sent when a slot is free)
  int drone = 0;           // 0 .. drones - 1
  int recording = 0;       // index into the recordings
  std::size_t call = 0;    // index into that recording's calls
  int64_t pass = 0;        // how many times this drone has gone through its recording before
  int64_t sequence = 0;    // 0, 1, 2, ... over all sends
};

// Drone d flies recording d % recordings.size(); at the end of it, it starts
// over (pass + 1), one mean interval after the last call.
class Schedule {
 public:
  // `recordings` is borrowed and must outlive the schedule; not empty.
  Schedule(const ScheduleOptions& options, const std::vector<Recording>* recordings);

  // The next send in time order, or nullopt when a bound is reached.
  std::optional<Send> Next();

  std::string DroneId(int drone) const;
  // "<drone id>/<pass>/<call>": unique per send within a run.
  std::string RequestId(const Send& send) const;
  const ScheduleOptions& options() const { return options_; }

 private:
  struct Pending {
    double at_s;
    int drone;
    bool operator>(const Pending& o) const { return at_s > o.at_s || (at_s == o.at_s && drone > o.drone); }
  };
  double CadenceTime(int drone, int64_t pass, std::size_t call) const;

  ScheduleOptions options_;
  const std::vector<Recording>* recordings_;
  std::vector<std::size_t> next_call_;   // per drone
  std::vector<int64_t> pass_;            // per drone
  std::priority_queue<Pending, std::vector<Pending>, std::greater<Pending>> cadence_;
  int64_t sequence_ = 0;
};

}  // namespace predrecon::loadtest
