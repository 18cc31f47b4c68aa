#include "server/health_service.h"

#include "core/grpc/grpc_status.h"
#include "server/auth_service.h"

namespace predrecon {

using grpc::health::v1::HealthCheckResponse;

void HealthService::SetServing(const std::string& service, bool serving) {
  absl::MutexLock lock(&mu_);
  if (shut_down_) return;
  statuses_[service] = serving ? HealthCheckResponse::SERVING : HealthCheckResponse::NOT_SERVING;
  ++generation_;
  changed_.SignalAll();
}

void HealthService::Shutdown() {
  absl::MutexLock lock(&mu_);
  for (auto& [name, status] : statuses_) status = HealthCheckResponse::NOT_SERVING;
  shut_down_ = true;
  ++generation_;
  changed_.SignalAll();
}

grpc::Status HealthService::Authenticate(const grpc::ServerContext* context) const {
  if (authorizer_ == nullptr) return grpc::Status::OK;
  return ToGrpcStatus(authorizer_->Authenticate(AuthorizationOf(context)));
}

grpc::Status HealthService::Check(grpc::ServerContext* context, const grpc::health::v1::HealthCheckRequest* request,
                                  HealthCheckResponse* response) {
  if (grpc::Status s = Authenticate(context); !s.ok()) return s;
  absl::MutexLock lock(&mu_);
  auto it = statuses_.find(request->service());
  if (it == statuses_.end()) return grpc::Status(grpc::StatusCode::NOT_FOUND, "unknown service");
  response->set_status(it->second);
  return grpc::Status::OK;
}

grpc::Status HealthService::Watch(grpc::ServerContext* context, const grpc::health::v1::HealthCheckRequest* request,
                                  grpc::ServerWriter<HealthCheckResponse>* writer) {
  if (grpc::Status s = Authenticate(context); !s.ok()) return s;
  int last_sent = -1;
  uint64_t seen = ~uint64_t{0};
  while (!context->IsCancelled()) {
    HealthCheckResponse update;
    bool done = false;
    {
      absl::MutexLock lock(&mu_);
      // Wake on a change, a shutdown, or every 100 ms to notice cancellation.
      if (generation_ == seen && !shut_down_) changed_.WaitWithTimeout(&mu_, absl::Milliseconds(100));
      seen = generation_;
      auto it = statuses_.find(request->service());
      update.set_status(it == statuses_.end() ? HealthCheckResponse::SERVICE_UNKNOWN : it->second);
      done = shut_down_;
    }
    if (update.status() != last_sent) {
      if (!writer->Write(update)) break;
      last_sent = update.status();
    }
    if (done) break;
  }
  return grpc::Status::OK;
}

}  // namespace predrecon
