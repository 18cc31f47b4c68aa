// Hosting the predrecon.v1 services: one gRPC server with either service or
// both, standard health checking (grpc.health.v1, one status per service),
// server reflection, message-size limits, keepalive, optional TLS and a
// graceful shutdown (health NOT_SERVING first, stop accepting, drain
// in-flight calls within a grace period, cancel the rest), per-RPC
// metrics in Prometheus text format on a port of their own (metrics.h), and
// admission control of Plan and Predict when asked for (admission.h).
//
// Thread-safety: Start, port, address and InProcessChannel may be called from
// any thread; call Shutdown once (the destructor calls it if needed).
#pragma once

#include <memory>
#include <string>
#include <vector>

#include "absl/status/statusor.h"
#include "absl/time/time.h"
#include "core/validation.h"
#include "server/admission.h"

namespace grpc {
class Channel;
class Server;
}  // namespace grpc

namespace predrecon {
namespace spm {
class SurfacePredictor;
class SurfacePredictionService;
}  // namespace spm
namespace planner {
class Planner;
class PlannerService;
}  // namespace planner

// The names the health service reports and reflection lists.
inline constexpr char kSurfacePredictionServiceName[] = "predrecon.v1.SurfacePrediction";
inline constexpr char kPlannerServiceName[] = "predrecon.v1.Planner";

struct ServerOptions {
  // HOST:PORT to listen on; port 0 picks a free one (see PredreconServer::port).
  std::string listen = "0.0.0.0:50051";
  bool enable_spm = true;
  bool enable_planner = true;
  // Largest request accepted, bytes (a palace-size map snapshot is < 1 MiB).
  int max_receive_message_bytes = 64 << 20;
  int max_send_message_bytes = 64 << 20;
  // Server-initiated keepalive pings, and how long to wait for the answer.
  absl::Duration keepalive_time = absl::Seconds(30);
  absl::Duration keepalive_timeout = absl::Seconds(10);
  // Shortest interval between client keepalive pings the server tolerates.
  absl::Duration min_client_ping_interval = absl::Seconds(10);
  // A connection that has not finished its HTTP/2 (and TLS) handshake this
  // long after it opened is closed: a client that connects and stalls holds
  // nothing for longer.
  absl::Duration handshake_timeout = absl::Seconds(10);
  // A connection without a call this long is closed with a GOAWAY (a client
  // reconnects when it calls again); absl::InfiniteDuration(): never.
  absl::Duration max_connection_idle = absl::Minutes(15);
  // Largest number of threads serving calls; 0 leaves gRPC's default.
  int max_threads = 0;
  // PEM files for TLS; both empty means plaintext (loopback, trusted networks).
  std::string tls_cert_file;
  std::string tls_key_file;
  // Mutual TLS: a PEM CA bundle; every client must present a certificate it
  // signed (the handshake fails otherwise). Needs tls_cert_file.
  std::string tls_client_ca_file;
  // Per-drone bearer tokens (auth.h): every Plan and Predict needs a token
  // allowed for its drone_id. Needs TLS (a bearer token in plaintext is
  // anyone's). Empty: no tokens.
  std::string token_file;
  // With tokens: whether grpc.health.v1 answers callers without one
  // (orchestrators' probes), and whether server reflection is served. Without
  // tokens both are open.
  bool open_health = true;
  bool open_reflection = true;
  // Let other processes bind the same port (SO_REUSEPORT). Off: a second
  // server on a busy port is an error, not a silent load split.
  bool allow_reuseport = false;
  // HOST:PORT of the Prometheus metrics endpoint (GET /metrics, server/
  // metrics.h); port 0 picks a free one (metrics_port); empty: no endpoint
  // (the metrics are still counted, for RpcMetrics users in-process).
  std::string metrics_listen;
  RequestLimits request_limits;
  // Drones whose decoded map, ESDF and internal space the built-in planner
  // keeps between their requests (least recently used out first; see
  // planner_service/drone_cache.h); 0: every request from scratch. Each kept
  // drone costs about what its map and ESDF take. Unused when a planner is
  // passed in (ServiceBackends::planner).
  int planner_cache_drones = 8;
  // Admission control of Planner.Plan and SurfacePrediction.Predict
  // (admission.h): off here (max_inflight 0) unless set; predrecon-server's
  // flags turn it on (--max_inflight_plan, --max_inflight_predict, ...).
  AdmissionLimits plan_admission;
  AdmissionLimits predict_admission;

  absl::Status Validate() const;
};

// Parses a --services value such as "spm,planner" into the options' flags.
absl::Status ParseServiceList(const std::string& list, ServerOptions* options);

// Borrowed implementations (they must outlive the server); a null planner is
// replaced by the hierarchical planner, a null predictor by one that answers
// UNIMPLEMENTED (predrecon-server passes the SPM inference engine when it
// is given --spm_weights).
struct ServerBackends {
  spm::SurfacePredictor* predictor = nullptr;
  planner::Planner* planner = nullptr;
};

class AdmittedPlannerService;
class AdmittedSurfacePredictionService;
class Authorizer;
class AuthorizedPlannerService;
class AuthorizedSurfacePredictionService;
class HealthService;
class MetricsHttpServer;
class RpcMetrics;

class PredreconServer {
 public:
  // Builds and starts the server. INVALID_ARGUMENT for bad options,
  // UNAVAILABLE when the address cannot be bound.
  static absl::StatusOr<std::unique_ptr<PredreconServer>> Start(const ServerOptions& options,
                                                                ServerBackends backends = {});
  ~PredreconServer();
  PredreconServer(const PredreconServer&) = delete;
  PredreconServer& operator=(const PredreconServer&) = delete;

  int port() const { return port_; }
  // The bound address, e.g. "127.0.0.1:43117".
  std::string address() const;
  std::vector<std::string> service_names() const;
  // The metrics endpoint's port; 0 without one.
  int metrics_port() const;
  // Every call's counts and times (the endpoint renders these).
  const RpcMetrics& metrics() const { return *metrics_; }
  // A channel to this server that skips the network (the embedded client).
  std::shared_ptr<grpc::Channel> InProcessChannel() const;

  // Health NOT_SERVING for every service, stop accepting calls, let calls in
  // flight finish for up to `grace`, then cancel what is left. Returns when
  // the server has stopped. Idempotent.
  void Shutdown(absl::Duration grace);
  // Blocks until Shutdown has completed.
  void Wait();
  // Reads the token file again (predrecon-server on SIGHUP); on error the
  // tokens in force stay. FAILED_PRECONDITION without a token file.
  absl::Status ReloadTokens();

 private:
  PredreconServer() = default;

  ServerOptions options_;
  int port_ = 0;
  std::unique_ptr<spm::SurfacePredictor> fallback_predictor_;
  std::unique_ptr<planner::Planner> fallback_planner_;
  std::unique_ptr<spm::SurfacePredictionService> spm_service_;
  std::unique_ptr<planner::PlannerService> planner_service_;
  std::unique_ptr<HealthService> health_;
  // Declared before server_: the interceptors borrow it until the server is gone.
  std::unique_ptr<RpcMetrics> metrics_;
  // Declared before server_ too: the registered services use them.
  std::unique_ptr<AdmissionController> plan_admission_;
  std::unique_ptr<AdmissionController> predict_admission_;
  std::unique_ptr<AdmittedPlannerService> admitted_planner_;
  std::unique_ptr<AdmittedSurfacePredictionService> admitted_spm_;
  std::unique_ptr<Authorizer> authorizer_;
  std::unique_ptr<AuthorizedPlannerService> authorized_planner_;
  std::unique_ptr<AuthorizedSurfacePredictionService> authorized_spm_;
  std::unique_ptr<grpc::Server> server_;
  std::unique_ptr<MetricsHttpServer> metrics_http_;
  bool shut_down_ = false;
};

}  // namespace predrecon
