#include "tools/loadtest/runner.h"

#include <algorithm>
#include <chrono>
#include <condition_variable>
#include <memory>
#include <mutex>
#include <thread>

#include <grpcpp/create_channel.h>
#include <grpcpp/generic/generic_stub.h>
#include <grpcpp/grpcpp.h>

#include "absl/strings/str_cat.h"
#include "client/report.h"
#include "core/grpc/drone_metadata.h"
#include "core/tsan_annotations.h"

namespace predrecon::loadtest {

absl::Status RunOptions::Validate() const {
  if (target.empty()) return absl::InvalidArgumentError("target: empty");
  if (concurrency < 1) return absl::InvalidArgumentError("concurrency: must be at least 1");
  if (!(deadline_ms > 0)) return absl::InvalidArgumentError("deadline_ms: must be > 0");
  if (max_message_bytes < 1) return absl::InvalidArgumentError("max_message_bytes: must be > 0");
  if (!(progress_period_s >= 0)) return absl::InvalidArgumentError("progress_period_s: must not be negative");
  return security.Validate();
}

namespace {

using Clock = std::chrono::steady_clock;

// What the callbacks share with the sending thread.
struct Shared {
  std::mutex mu;
  std::condition_variable cv;
  std::vector<CallRecord> records;
  int64_t outstanding = 0;
  std::vector<std::string> first_error = std::vector<std::string>(17);
  int64_t sent = 0, errors = 0;
  Clock::time_point last_completion;
};

// One call in flight: gRPC runs OnDone on one of its threads when the call
// ends. Everything the sending thread wrote to the call is handed over to that
// thread (TsanHandOff/TsanReceive: gRPC's own ordering is invisible to TSan).
class Call : public grpc::ClientUnaryReactor {
 public:
  Call(Shared* shared, Clock::time_point due) : shared_(shared), due_(due) {}

  grpc::ClientContext context;
  grpc::ByteBuffer request, response;
  CallRecord record;
  // For a Plan sent with a map delta: what sending it again whole takes.
  grpc::GenericStub* stub = nullptr;
  const RecordedCall* recorded = nullptr;
  std::string suffix, drone_id;
  std::chrono::system_clock::time_point deadline;

  // Sends `body` + suffix (the recorded bytes are borrowed, not copied).
  void Start(const std::string& body) {
    grpc::Slice slices[2] = {grpc::Slice(body.data(), body.size(), grpc::Slice::STATIC_SLICE), grpc::Slice(suffix)};
    request = grpc::ByteBuffer(slices, 2);
    context.set_deadline(deadline);  // gRPC takes the system clock
    if (DroneIdFitsMetadata(drone_id)) context.AddMetadata(kDroneIdMetadataKey, drone_id);
    TsanHandOff(this);  // gRPC hands the call to its callback thread
    stub->PrepareUnaryCall(&context, RpcMethod(record.rpc), grpc::StubOptions(), &request, &response, this);
    StartCall();
  }

  void OnDone(const grpc::Status& status) override {
    TsanReceive(this);
    if (status.error_code() == grpc::StatusCode::FAILED_PRECONDITION && !record.whole_map_retry &&
        recorded != nullptr && !recorded->whole_body.empty()) {
      // The planner lacks the delta's base: the whole map at once, as the
      // flight client does. The retry takes this call's place in flight.
      auto* retry = new Call(shared_, due_);
      retry->record = record;
      retry->record.whole_map_retry = true;
      retry->stub = stub;
      retry->recorded = recorded;
      retry->suffix = suffix;
      retry->drone_id = drone_id;
      retry->deadline = deadline;
      const std::string& whole = recorded->whole_body;
      delete this;
      retry->Start(whole);
      return;
    }
    const Clock::time_point now = Clock::now();
    CallRecord done = record;
    done.latency_ms = std::chrono::duration<double, std::milli>(now - due_).count();
    done.code = static_cast<int>(status.error_code());
    done.response_bytes = status.ok() ? static_cast<int64_t>(response.Length()) : 0;
    Shared* shared = shared_;
    // The call is gone before RunLoad can see it completed (its return
    // destroys what the call borrows).
    delete this;
    std::lock_guard<std::mutex> lock(shared->mu);
    shared->records.push_back(done);
    if (!status.ok()) {
      ++shared->errors;
      const int code = std::clamp(done.code, 0, 16);
      if (shared->first_error[code].empty())
        shared->first_error[code] = status.error_message().empty() ? "(no message)" : status.error_message();
    }
    --shared->outstanding;
    shared->last_completion = std::max(shared->last_completion, now);
    shared->cv.notify_all();
  }

 private:
  Shared* const shared_;
  const Clock::time_point due_;
};

double Seconds(Clock::duration d) { return std::chrono::duration<double>(d).count(); }

}  // namespace

absl::StatusOr<RunResult> RunLoad(const RunOptions& options, Schedule* schedule, const std::vector<Recording>& recordings) {
  if (absl::Status s = options.Validate(); !s.ok()) return s;
  if (absl::Status s = schedule->options().Validate(); !s.ok()) return s;
  const ScheduleOptions& so = schedule->options();

  // One channel per drone, each with its own connection (a local subchannel
  // pool: by default gRPC shares one connection between channels of the same
  // target and arguments).
  auto creds = MakeChannelCredentials(options.security);
  if (!creds.ok()) return creds.status();
  std::vector<std::shared_ptr<grpc::Channel>> channels;
  std::vector<std::unique_ptr<grpc::GenericStub>> stubs;
  for (int d = 0; d < so.drones; ++d) {
    grpc::ChannelArguments args;
    args.SetMaxSendMessageSize(options.max_message_bytes);
    args.SetMaxReceiveMessageSize(options.max_message_bytes);
    args.SetInt(GRPC_ARG_USE_LOCAL_SUBCHANNEL_POOL, 1);
    auto channel = grpc::CreateCustomChannel(options.target, *creds, args);
    if (channel == nullptr) return absl::InvalidArgumentError(absl::StrCat("target: ", options.target, " is not a gRPC target"));
    channel->GetState(/*try_to_connect=*/true);
    stubs.push_back(std::make_unique<grpc::GenericStub>(channel));
    channels.push_back(std::move(channel));
  }
  // Connect before the clock starts, so the first calls do not pay for it;
  // an unreachable target is not an error here: its calls fail and are counted.
  const auto connect_by = std::chrono::system_clock::now() + std::chrono::seconds(2);
  for (auto& c : channels) c->WaitForConnected(connect_by);

  Shared shared;
  const Clock::time_point t0 = Clock::now();
  shared.last_completion = t0;
  const bool closed = so.mode == Mode::kClosed;
  const auto deadline = std::chrono::microseconds(static_cast<int64_t>(options.deadline_ms * 1000));

  // Progress from a helper thread.
  bool finished = false;
  std::thread reporter;
  if (options.progress && options.progress_period_s > 0) {
    reporter = std::thread([&] {
      std::size_t seen = 0;
      std::unique_lock<std::mutex> lock(shared.mu);
      while (!finished) {
        shared.cv.wait_for(lock, std::chrono::duration<double>(options.progress_period_s), [&] { return finished; });
        if (finished) break;
        Progress p;
        p.elapsed_s = Seconds(Clock::now() - t0);
        p.sent = shared.sent;
        p.completed = static_cast<int64_t>(shared.records.size());
        p.in_flight = shared.outstanding;
        p.errors = shared.errors;
        std::vector<double> recent[kRpcCount];
        for (std::size_t i = seen; i < shared.records.size(); ++i) {
          const CallRecord& r = shared.records[i];
          if (r.code == 0) recent[static_cast<int>(r.rpc)].push_back(r.latency_ms);
        }
        seen = shared.records.size();
        for (int k = 0; k < kRpcCount; ++k) {
          p.recent_count[k] = static_cast<int64_t>(recent[k].size());
          p.recent_p50_ms[k] = client::Percentile(recent[k], 50);
          p.recent_p99_ms[k] = client::Percentile(recent[k], 99);
        }
        lock.unlock();
        options.progress(p);
        lock.lock();
      }
    });
  }

  RunResult result;
  auto stopped = [&] { return options.stop != nullptr && options.stop->load(); };
  while (!stopped()) {
    std::optional<Send> send = schedule->Next();
    if (!send) break;
    Clock::time_point due;
    if (closed) {
      std::unique_lock<std::mutex> lock(shared.mu);
      // A slot, or the end of the run's time.
      auto has_slot = [&] { return shared.outstanding < options.concurrency || stopped(); };
      if (so.duration_s > 0) {
        const auto end = t0 + std::chrono::duration_cast<Clock::duration>(std::chrono::duration<double>(so.duration_s));
        while (!has_slot() && Clock::now() < end) shared.cv.wait_until(lock, std::min(end, Clock::now() + std::chrono::milliseconds(100)));
        if (Clock::now() >= end) break;
      } else {
        while (!has_slot()) shared.cv.wait_for(lock, std::chrono::milliseconds(100));
      }
      if (stopped()) break;
      due = Clock::now();
    } else {
      due = t0 + std::chrono::duration_cast<Clock::duration>(std::chrono::duration<double>(send->at_s));
      // Sleep in short steps so a stop request is seen.
      while (!stopped() && Clock::now() < due) std::this_thread::sleep_until(std::min(due, Clock::now() + std::chrono::milliseconds(100)));
      if (stopped()) break;
    }
    const RecordedCall& recorded = recordings[send->recording].calls[send->call];
    auto* call = new Call(&shared, due);
    call->record.rpc = recorded.rpc;
    call->record.drone = send->drone;
    call->record.scheduled_s = Seconds(due - t0);
    call->suffix = IdentitySuffix(schedule->DroneId(send->drone), schedule->RequestId(*send));
    call->drone_id = schedule->DroneId(send->drone);
    call->stub = stubs[send->drone].get();
    call->recorded = &recorded;
    const Clock::time_point sent = Clock::now();
    call->record.sent_s = Seconds(sent - t0);
    call->deadline = std::chrono::system_clock::now() + deadline;
    {
      std::lock_guard<std::mutex> lock(shared.mu);
      ++shared.outstanding;
      ++shared.sent;
    }
    result.schedule_end_s = call->record.sent_s;
    call->Start(recorded.body);
  }
  result.stopped = stopped();

  // Wait for the calls in flight; gRPC ends each at its deadline at the latest.
  {
    std::unique_lock<std::mutex> lock(shared.mu);
    shared.cv.wait(lock, [&] { return shared.outstanding == 0; });
    finished = true;
  }
  shared.cv.notify_all();
  if (reporter.joinable()) reporter.join();
  std::lock_guard<std::mutex> lock(shared.mu);
  result.calls = std::move(shared.records);
  result.wall_s = Seconds(shared.last_completion - t0);
  result.first_error_by_code = std::move(shared.first_error);
  return result;
}

}  // namespace predrecon::loadtest
