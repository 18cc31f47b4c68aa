// The two services a flight client calls, SurfacePrediction and Planner, over
// gRPC: embedded (a PredreconServer started in this process, reached through
// its in-process channel: the same stubs and serialisation as remote calls,
// without the network) or remote (HOST:PORT, or any gRPC target such as
// dns:///planner:50051). Each service is chosen separately.
//
// Thread-safety: Predict and Plan may be called from several threads.
#pragma once

#include <memory>
#include <string>

#include "absl/status/statusor.h"
#include "absl/time/time.h"
#include "core/grpc/channel_security.h"
#include "predrecon/v1/planner.pb.h"
#include "predrecon/v1/spm.pb.h"

namespace predrecon {
namespace spm {
class SurfacePredictor;
}  // namespace spm
namespace planner {
class Planner;
}  // namespace planner

namespace client {

struct ServiceOptions {
  // gRPC targets; empty: the embedded service.
  std::string planner_address;
  std::string spm_address;
  // Implementations behind the embedded services (borrowed, must outlive the
  // MissionServices); null: the server's defaults (the hierarchical planner;
  // the SPM the server ships, which answers UNIMPLEMENTED until one lands).
  spm::SurfacePredictor* predictor = nullptr;
  planner::Planner* planner = nullptr;
  // How long to wait for a remote service to accept a connection.
  absl::Duration connect_timeout = absl::Seconds(5);
  // Largest message either way, bytes.
  int max_message_bytes = 64 << 20;
  // TLS, client certificate and bearer token for the remote services
  // (docs/security.md); the embedded ones need none.
  ChannelSecurity security;
};

class MissionServices {
 public:
  // Starts the embedded server when a service is embedded, and connects to
  // the remote ones. Errors: kUnavailable naming the address when a remote
  // service cannot be reached within connect_timeout; those of
  // PredreconServer::Start.
  static absl::StatusOr<std::unique_ptr<MissionServices>> Connect(const ServiceOptions& options);
  ~MissionServices();
  MissionServices(const MissionServices&) = delete;
  MissionServices& operator=(const MissionServices&) = delete;

  // One call with a deadline `timeout` from now; the status is the RPC's
  // (the code and message the service sent, or the transport's).
  absl::StatusOr<v1::PredictResponse> Predict(const v1::PredictRequest& request, absl::Duration timeout);
  absl::StatusOr<v1::PlanResponse> Plan(const v1::PlanRequest& request, absl::Duration timeout);

  // "embedded" or the address, for logs and the report.
  const std::string& planner_endpoint() const;
  const std::string& spm_endpoint() const;

 private:
  struct Impl;
  explicit MissionServices(std::unique_ptr<Impl> impl);
  std::unique_ptr<Impl> impl_;
};

}  // namespace client
}  // namespace predrecon
