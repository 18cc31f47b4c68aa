#include "tools/loadtest/workload.h"

#include <algorithm>
#include <cmath>

#include "absl/strings/str_cat.h"
#include "core/recorded_mission.h"

namespace predrecon::loadtest {

const char* RpcName(Rpc rpc) { return rpc == Rpc::kPlan ? "Plan" : "Predict"; }

const char* RpcMethod(Rpc rpc) {
  return rpc == Rpc::kPlan ? "/predrecon.v1.Planner/Plan" : "/predrecon.v1.SurfacePrediction/Predict";
}

const char* ModeName(Mode mode) {
  switch (mode) {
    case Mode::kCadence: return "cadence";
    case Mode::kRate: return "rate";
    case Mode::kClosed: return "closed";
  }
  return "?";
}

absl::StatusOr<Mode> ParseMode(const std::string& name) {
  for (Mode m : {Mode::kCadence, Mode::kRate, Mode::kClosed})
    if (name == ModeName(m)) return m;
  return absl::InvalidArgumentError(absl::StrCat("mode: \"", name, "\" is not cadence, rate or closed"));
}

absl::StatusOr<Recording> LoadRecording(const std::string& path, const WorkloadOptions& options,
                                        absl::Status* truncated) {
  auto mission = ReadRecordedMission(path, options.max_cycles);
  if (!mission.ok()) return mission.status();
  if (truncated != nullptr) *truncated = mission->truncated;
  Recording r;
  r.path = path;
  r.scene = mission->header.scene();
  r.cycles = static_cast<int64_t>(mission->cycles.size());
  const double t0 = mission->cycles.front().time_s();
  for (std::size_t c = 0; c < mission->cycles.size(); ++c) {
    v1::RecordedPlanningCycle& cycle = mission->cycles[c];
    const double t = std::max(0.0, cycle.time_s() - t0);
    if (options.predict && cycle.has_predict_request()) {
      v1::PredictRequest* q = cycle.mutable_predict_request();
      q->clear_drone_id();
      q->clear_request_id();
      r.calls.push_back({Rpc::kPredict, t, q->SerializeAsString(), ""});
      if (options.predict_period_s > 0 && c + 1 < mission->cycles.size()) {
        const double next = mission->cycles[c + 1].time_s() - t0;
        // Up to 10000 repeats per cycle: a guard against a period far below the cycle interval.
        for (int k = 1; k <= 10000 && t + k * options.predict_period_s < next - 1e-9; ++k)
          r.calls.push_back({Rpc::kPredict, t + k * options.predict_period_s, r.calls.back().body, ""});
      }
    }
    if (options.plan && cycle.has_plan_request()) {
      v1::PlanRequest* q = cycle.mutable_plan_request();
      q->clear_drone_id();
      q->clear_request_id();
      std::string whole;
      if (q->map().has_base()) {
        v1::PlanRequest with_whole_map = *q;
        *with_whole_map.mutable_map() = mission->WholeMap(c);
        whole = with_whole_map.SerializeAsString();
      }
      if (!whole.empty() && !options.snapshot_deltas) {
        r.calls.push_back({Rpc::kPlan, t, std::move(whole), ""});
      } else {
        r.calls.push_back({Rpc::kPlan, t, q->SerializeAsString(), std::move(whole)});
      }
    }
  }
  if (r.calls.empty()) {
    return absl::FailedPreconditionError(absl::StrCat(path, ": none of its ", r.cycles, " cycles holds a ",
                                                      options.plan && options.predict ? "Plan or Predict"
                                                      : options.plan                  ? "Plan"
                                                                                      : "Predict",
                                                      " request"));
  }
  // Recordings are written in time order; keep a cycle's Predict before its Plan if one is not.
  std::stable_sort(r.calls.begin(), r.calls.end(),
                   [](const RecordedCall& a, const RecordedCall& b) { return a.time_s < b.time_s; });
  r.span_s = r.calls.back().time_s;
  r.mean_interval_s = r.cycles > 1 && r.span_s > 0 ? r.span_s / (r.cycles - 1) : 1.0;
  return r;
}

namespace {

void AppendVarint(uint64_t v, std::string* out) {
  while (v >= 0x80) {
    out->push_back(static_cast<char>((v & 0x7f) | 0x80));
    v >>= 7;
  }
  out->push_back(static_cast<char>(v));
}

void AppendStringField(int field, const std::string& value, std::string* out) {
  AppendVarint(static_cast<uint64_t>(field) << 3 | 2, out);  // wire type 2: length-delimited
  AppendVarint(value.size(), out);
  out->append(value);
}

}  // namespace

std::string IdentitySuffix(const std::string& drone_id, const std::string& request_id) {
  std::string out;
  if (!drone_id.empty()) AppendStringField(1, drone_id, &out);
  if (!request_id.empty()) AppendStringField(2, request_id, &out);
  return out;
}

absl::Status ScheduleOptions::Validate() const {
  if (drones < 1) return absl::InvalidArgumentError("drones: must be at least 1");
  if (!(duration_s >= 0) || count < 0) return absl::InvalidArgumentError("duration_s, count: must not be negative");
  if (duration_s == 0 && count == 0) {
    return absl::InvalidArgumentError("duration_s, count: give a duration or a count (or both) to bound the run");
  }
  if (mode == Mode::kRate && !(rate_hz > 0 && std::isfinite(rate_hz))) {
    return absl::InvalidArgumentError("rate_hz: must be > 0 in rate mode");
  }
  if (mode == Mode::kCadence && !(speed > 0 && std::isfinite(speed))) {
    return absl::InvalidArgumentError("speed: must be > 0");
  }
  if (drone_prefix.empty()) return absl::InvalidArgumentError("drone_prefix: must not be empty");
  return absl::OkStatus();
}

Schedule::Schedule(const ScheduleOptions& options, const std::vector<Recording>* recordings)
    : options_(options), recordings_(recordings), next_call_(options.drones, 0), pass_(options.drones, 0) {
  if (options_.mode == Mode::kCadence) {
    for (int d = 0; d < options_.drones; ++d) cadence_.push({CadenceTime(d, 0, 0), d});
  }
}

double Schedule::CadenceTime(int drone, int64_t pass, std::size_t call) const {
  const Recording& r = (*recordings_)[drone % recordings_->size()];
  const double stagger =
      options_.stagger_s >= 0 ? options_.stagger_s : r.mean_interval_s / options_.speed / options_.drones;
  return drone * stagger + (pass * (r.span_s + r.mean_interval_s) + r.calls[call].time_s) / options_.speed;
}

std::optional<Send> Schedule::Next() {
  if (options_.count > 0 && sequence_ >= options_.count) return std::nullopt;
  Send s;
  s.sequence = sequence_;
  switch (options_.mode) {
    case Mode::kCadence: {
      const Pending p = cadence_.top();
      cadence_.pop();
      s.drone = p.drone;
      s.at_s = p.at_s;
      break;
    }
    case Mode::kRate:
      s.drone = static_cast<int>(sequence_ % options_.drones);
      s.at_s = sequence_ / options_.rate_hz;
      break;
    case Mode::kClosed:
      s.drone = static_cast<int>(sequence_ % options_.drones);
      s.at_s = 0;
      break;
  }
  if (options_.mode != Mode::kClosed && options_.duration_s > 0 && s.at_s >= options_.duration_s) return std::nullopt;
  const int d = s.drone;
  s.recording = static_cast<int>(d % recordings_->size());
  s.call = next_call_[d];
  s.pass = pass_[d];
  // Advance the drone.
  if (++next_call_[d] == (*recordings_)[s.recording].calls.size()) {
    next_call_[d] = 0;
    ++pass_[d];
  }
  if (options_.mode == Mode::kCadence) cadence_.push({CadenceTime(d, pass_[d], next_call_[d]), d});
  ++sequence_;
  return s;
}

std::string Schedule::DroneId(int drone) const { return absl::StrCat(options_.drone_prefix, drone); }

std::string Schedule::RequestId(const Send& send) const {
  return absl::StrCat(DroneId(send.drone), "/", send.pass, "/", send.call);
}

}  // namespace predrecon::loadtest
