// grpc.health.v1.Health for predrecon-server: one status per service name
// ("" is the whole server). Our own rather than gRPC's default service,
// because that one keeps Watch streams open through a shutdown, and an
// orchestrator's open watch would then hold the drain for the whole grace
// period. Here Shutdown() sends NOT_SERVING to every watcher and ends its
// stream, so only real calls are drained.
//
// Thread-safety: all methods may be called from any thread.
#pragma once

#include <map>
#include <string>

#include "absl/synchronization/mutex.h"
#include "grpc/health/v1/health.grpc.pb.h"
#include "server/auth.h"

namespace predrecon {

class HealthService final : public grpc::health::v1::Health::Service {
 public:
  using ServingStatus = grpc::health::v1::HealthCheckResponse::ServingStatus;

  // Sets the status of `service`; ignored after Shutdown().
  void SetServing(const std::string& service, bool serving);
  // Every service NOT_SERVING; watchers get that update and their streams end.
  void Shutdown();
  // Closed health: Check and Watch need a known token (auth.h). Borrowed; set
  // before the server starts. Null (the default): open to anyone.
  void RequireToken(const Authorizer* authorizer) { authorizer_ = authorizer; }

  grpc::Status Check(grpc::ServerContext* context, const grpc::health::v1::HealthCheckRequest* request,
                     grpc::health::v1::HealthCheckResponse* response) override;
  grpc::Status Watch(grpc::ServerContext* context, const grpc::health::v1::HealthCheckRequest* request,
                     grpc::ServerWriter<grpc::health::v1::HealthCheckResponse>* writer) override;

 private:
  grpc::Status Authenticate(const grpc::ServerContext* context) const;

  const Authorizer* authorizer_ = nullptr;
  absl::Mutex mu_;
  absl::CondVar changed_;
  std::map<std::string, ServingStatus> statuses_ ABSL_GUARDED_BY(mu_);
  uint64_t generation_ ABSL_GUARDED_BY(mu_) = 0;
  bool shut_down_ ABSL_GUARDED_BY(mu_) = false;
};

}  // namespace predrecon
