#include "server/server.h"

#include <grpcpp/ext/proto_server_reflection_plugin.h>
#include <grpcpp/grpcpp.h>

#include <algorithm>
#include <fstream>
#include <limits>
#include <sstream>

#include "absl/strings/str_cat.h"
#include "absl/strings/str_split.h"
#include "absl/strings/strip.h"
#include "planner_service/hierarchical_planner.h"
#include "planner_service/planner_grpc_service.h"
#include "server/admission_service.h"
#include "server/auth.h"
#include "server/auth_service.h"
#include "server/health_service.h"
#include "server/metrics.h"
#include "server/metrics_http.h"
#include "server/metrics_interceptor.h"
#include "spm_service/spm_grpc_service.h"

namespace predrecon {
namespace {

// Leaves server reflection out of one server (the plugin registers itself
// with every ServerBuilder of the process).
class WithoutReflection final : public grpc::ServerBuilderOption {
 public:
  void UpdateArguments(grpc::ChannelArguments*) override {}
  void UpdatePlugins(std::vector<std::unique_ptr<grpc::ServerBuilderPlugin>>* plugins) override {
    plugins->erase(std::remove_if(plugins->begin(), plugins->end(),
                                  [](const std::unique_ptr<grpc::ServerBuilderPlugin>& p) {
                                    return p->name().find("reflection") != std::string::npos;
                                  }),
                   plugins->end());
  }
};

absl::StatusOr<std::string> ReadFile(const std::string& path, const char* flag) {
  std::ifstream in(path);
  if (!in) return absl::InvalidArgumentError(absl::StrCat(flag, ": cannot read ", path));
  std::stringstream s;
  s << in.rdbuf();
  return s.str();
}

int ToMs(absl::Duration d) {
  return static_cast<int>(std::min<int64_t>(absl::ToInt64Milliseconds(d), std::numeric_limits<int>::max()));
}

// A controller for `service` that reports to `metrics`; null when off.
std::unique_ptr<AdmissionController> MakeAdmission(const char* service, const char* method,
                                                   const AdmissionLimits& limits, RpcMetrics* metrics) {
  if (!limits.enabled()) return nullptr;
  AdmissionObserver observer;
  const std::string name = service;
  observer.on_change = [metrics, name](int64_t running, int64_t queued) {
    metrics->SetAdmissionState(name, running, queued);
  };
  observer.on_refused = [metrics, name](AdmissionRefusal r) { metrics->AdmissionRefused(name, r); };
  return std::make_unique<AdmissionController>(absl::StrCat(service, "/", method), limits, std::move(observer));
}

}  // namespace

absl::Status ServerOptions::Validate() const {
  if (listen.empty() || listen.rfind(':') == std::string::npos) {
    return absl::InvalidArgumentError(absl::StrCat("listen: expected HOST:PORT, got \"", listen, "\""));
  }
  if (!enable_spm && !enable_planner) return absl::InvalidArgumentError("services: enable at least one service");
  if (planner_cache_drones < 0 || planner_cache_drones > 4096) {
    return absl::InvalidArgumentError(
        absl::StrCat("planner_cache_drones: must be in [0, 4096], got ", planner_cache_drones));
  }
  if (max_receive_message_bytes < 1024) return absl::InvalidArgumentError("max_receive_message_bytes: must be >= 1024");
  if (max_send_message_bytes < 1024) return absl::InvalidArgumentError("max_send_message_bytes: must be >= 1024");
  if (keepalive_time <= absl::ZeroDuration()) return absl::InvalidArgumentError("keepalive_time: must be > 0");
  if (keepalive_timeout <= absl::ZeroDuration()) return absl::InvalidArgumentError("keepalive_timeout: must be > 0");
  if (handshake_timeout <= absl::ZeroDuration() || handshake_timeout == absl::InfiniteDuration()) {
    return absl::InvalidArgumentError("handshake_timeout: must be > 0 and finite");
  }
  if (max_connection_idle <= absl::ZeroDuration()) return absl::InvalidArgumentError("max_connection_idle: must be > 0");
  if (max_threads < 0) return absl::InvalidArgumentError("max_threads: must be >= 0");
  if (tls_cert_file.empty() != tls_key_file.empty()) {
    return absl::InvalidArgumentError("tls_cert_file, tls_key_file: give both or neither");
  }
  if (!tls_client_ca_file.empty() && tls_cert_file.empty()) {
    return absl::InvalidArgumentError("tls_client_ca_file: mutual TLS needs the server's own tls_cert_file and tls_key_file");
  }
  if (!token_file.empty() && tls_cert_file.empty()) {
    return absl::InvalidArgumentError(
        "token_file: bearer tokens need TLS (tls_cert_file, tls_key_file): in plaintext anyone on the path reads them");
  }
  if (absl::Status s = plan_admission.Validate(); !s.ok()) {
    return absl::InvalidArgumentError(absl::StrCat("plan_admission.", s.message()));
  }
  if (absl::Status s = predict_admission.Validate(); !s.ok()) {
    return absl::InvalidArgumentError(absl::StrCat("predict_admission.", s.message()));
  }
  return absl::OkStatus();
}

absl::Status ParseServiceList(const std::string& list, ServerOptions* options) {
  options->enable_spm = false;
  options->enable_planner = false;
  for (absl::string_view name : absl::StrSplit(list, ',', absl::SkipWhitespace())) {
    name = absl::StripAsciiWhitespace(name);
    if (name == "spm") {
      options->enable_spm = true;
    } else if (name == "planner") {
      options->enable_planner = true;
    } else {
      return absl::InvalidArgumentError(
          absl::StrCat("services: unknown service \"", name, "\" (known: spm, planner)"));
    }
  }
  if (!options->enable_spm && !options->enable_planner) {
    return absl::InvalidArgumentError("services: name at least one of spm, planner");
  }
  return absl::OkStatus();
}

absl::StatusOr<std::unique_ptr<PredreconServer>> PredreconServer::Start(const ServerOptions& options,
                                                                        ServerBackends backends) {
  if (absl::Status s = options.Validate(); !s.ok()) return s;
  std::unique_ptr<PredreconServer> self(new PredreconServer());
  self->options_ = options;

  std::shared_ptr<grpc::ServerCredentials> creds = grpc::InsecureServerCredentials();
  if (!options.tls_cert_file.empty()) {
    auto cert = ReadFile(options.tls_cert_file, "tls_cert_file");
    if (!cert.ok()) return cert.status();
    auto key = ReadFile(options.tls_key_file, "tls_key_file");
    if (!key.ok()) return key.status();
    grpc::SslServerCredentialsOptions ssl(GRPC_SSL_DONT_REQUEST_CLIENT_CERTIFICATE);
    ssl.pem_key_cert_pairs.push_back({*key, *cert});
    if (!options.tls_client_ca_file.empty()) {
      auto ca = ReadFile(options.tls_client_ca_file, "tls_client_ca_file");
      if (!ca.ok()) return ca.status();
      ssl.pem_root_certs = *ca;
      ssl.client_certificate_request = GRPC_SSL_REQUEST_AND_REQUIRE_CLIENT_CERTIFICATE_AND_VERIFY;
    }
    creds = grpc::SslServerCredentials(ssl);
  }
  if (!options.token_file.empty()) {
    auto authorizer = Authorizer::Load(options.token_file);
    if (!authorizer.ok()) return authorizer.status();
    self->authorizer_ = *std::move(authorizer);
  }

  self->metrics_ = std::make_unique<RpcMetrics>();
  grpc::EnableDefaultHealthCheckService(false);
  grpc::reflection::InitProtoReflectionServerBuilderPlugin();
  grpc::ServerBuilder builder;
  if (self->authorizer_ && !options.open_reflection) builder.SetOption(std::make_unique<WithoutReflection>());
  builder.AddListeningPort(options.listen, creds, &self->port_);
  builder.SetMaxReceiveMessageSize(options.max_receive_message_bytes);
  builder.SetMaxSendMessageSize(options.max_send_message_bytes);
  builder.AddChannelArgument(GRPC_ARG_KEEPALIVE_TIME_MS, ToMs(options.keepalive_time));
  builder.AddChannelArgument(GRPC_ARG_KEEPALIVE_TIMEOUT_MS, ToMs(options.keepalive_timeout));
  builder.AddChannelArgument(GRPC_ARG_KEEPALIVE_PERMIT_WITHOUT_CALLS, 1);
  builder.AddChannelArgument(GRPC_ARG_HTTP2_MIN_RECV_PING_INTERVAL_WITHOUT_DATA_MS,
                             ToMs(options.min_client_ping_interval));
  builder.AddChannelArgument(GRPC_ARG_HTTP2_MAX_PING_STRIKES, 2);
  builder.AddChannelArgument(GRPC_ARG_SERVER_HANDSHAKE_TIMEOUT_MS, ToMs(options.handshake_timeout));
  if (options.max_connection_idle != absl::InfiniteDuration()) {
    builder.AddChannelArgument(GRPC_ARG_MAX_CONNECTION_IDLE_MS, ToMs(options.max_connection_idle));
  }
  builder.AddChannelArgument(GRPC_ARG_ALLOW_REUSEPORT, options.allow_reuseport ? 1 : 0);
  self->health_ = std::make_unique<HealthService>();
  if (self->authorizer_ && !options.open_health) self->health_->RequireToken(self->authorizer_.get());
  builder.RegisterService(self->health_.get());
  if (options.max_threads > 0) {
    grpc::ResourceQuota quota("predrecon-server");
    quota.SetMaxThreads(options.max_threads);
    builder.SetResourceQuota(quota);
  }

  if (options.enable_spm) {
    spm::SurfacePredictor* predictor = backends.predictor;
    if (predictor == nullptr) {
      self->fallback_predictor_ = spm::MakeUnavailableSurfacePredictor(
          "SurfacePrediction: no SPM model loaded (start predrecon-server with --spm_weights=PATH)");
      predictor = self->fallback_predictor_.get();
    }
    self->spm_service_ = std::make_unique<spm::SurfacePredictionService>(predictor, options.request_limits);
    self->predict_admission_ = MakeAdmission(kSurfacePredictionServiceName, "Predict", options.predict_admission,
                                             self->metrics_.get());
    v1::SurfacePrediction::Service* spm = self->spm_service_.get();
    if (self->predict_admission_) {
      self->admitted_spm_ = std::make_unique<AdmittedSurfacePredictionService>(spm, self->predict_admission_.get());
      spm = self->admitted_spm_.get();
    }
    if (self->authorizer_) {  // tokens first: a refused caller takes no queue slot
      self->authorized_spm_ = std::make_unique<AuthorizedSurfacePredictionService>(spm, self->authorizer_.get());
      spm = self->authorized_spm_.get();
    }
    builder.RegisterService(spm);
  }
  if (options.enable_planner) {
    planner::Planner* planner = backends.planner;
    if (planner == nullptr) {
      planner::HierarchicalPlannerOptions planner_options;
      planner_options.cache_drones = options.planner_cache_drones;
      self->fallback_planner_ = planner::MakeHierarchicalPlanner(planner_options);
      planner = self->fallback_planner_.get();
    }
    self->planner_service_ = std::make_unique<planner::PlannerService>(planner, options.request_limits);
    self->plan_admission_ =
        MakeAdmission(kPlannerServiceName, "Plan", options.plan_admission, self->metrics_.get());
    v1::Planner::Service* service = self->planner_service_.get();
    if (self->plan_admission_) {
      self->admitted_planner_ = std::make_unique<AdmittedPlannerService>(service, self->plan_admission_.get());
      service = self->admitted_planner_.get();
    }
    if (self->authorizer_) {
      self->authorized_planner_ = std::make_unique<AuthorizedPlannerService>(service, self->authorizer_.get());
      service = self->authorized_planner_.get();
    }
    builder.RegisterService(service);
  }

  std::vector<std::unique_ptr<grpc::experimental::ServerInterceptorFactoryInterface>> interceptors;
  interceptors.push_back(MakeMetricsInterceptorFactory(self->metrics_.get()));
  builder.experimental().SetInterceptorCreators(std::move(interceptors));

  self->server_ = builder.BuildAndStart();
  if (!self->server_ || self->port_ == 0) {
    return absl::UnavailableError(absl::StrCat("listen: cannot bind ", options.listen));
  }
  if (!options.metrics_listen.empty()) {
    RpcMetrics* metrics = self->metrics_.get();
    auto http = MetricsHttpServer::Start(options.metrics_listen, [metrics] { return metrics->RenderPrometheusText(); });
    if (!http.ok()) return http.status();
    self->metrics_http_ = std::move(*http);
  }
  for (const std::string& name : self->service_names()) self->health_->SetServing(name, true);
  self->health_->SetServing("", true);
  return self;
}

PredreconServer::~PredreconServer() { Shutdown(absl::ZeroDuration()); }

std::string PredreconServer::address() const {
  const std::string host = options_.listen.substr(0, options_.listen.rfind(':'));
  return absl::StrCat(host, ":", port_);
}

int PredreconServer::metrics_port() const { return metrics_http_ ? metrics_http_->port() : 0; }

std::vector<std::string> PredreconServer::service_names() const {
  std::vector<std::string> names;
  if (spm_service_) names.emplace_back(kSurfacePredictionServiceName);
  if (planner_service_) names.emplace_back(kPlannerServiceName);
  return names;
}

std::shared_ptr<grpc::Channel> PredreconServer::InProcessChannel() const {
  grpc::ChannelArguments args;
  args.SetMaxReceiveMessageSize(options_.max_send_message_bytes);
  args.SetMaxSendMessageSize(options_.max_receive_message_bytes);
  return server_->InProcessChannel(args);
}

void PredreconServer::Shutdown(absl::Duration grace) {
  if (shut_down_ || !server_) return;
  shut_down_ = true;
  // Load balancers and orchestrators see NOT_SERVING before the listener closes.
  health_->Shutdown();
  server_->Shutdown(std::chrono::system_clock::now() + absl::ToChronoMilliseconds(grace));
  server_->Wait();
  if (metrics_http_) metrics_http_->Stop();  // after the drain, so scrapes see it
}

absl::Status PredreconServer::ReloadTokens() {
  if (!authorizer_) return absl::FailedPreconditionError("no token_file: nothing to reload");
  return authorizer_->Reload();
}

void PredreconServer::Wait() {
  if (server_) server_->Wait();
}

}  // namespace predrecon
