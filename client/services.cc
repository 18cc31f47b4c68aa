// Embedded and remote service stubs for the flight client.
#include "client/services.h"

#include <grpcpp/grpcpp.h>

#include <chrono>

#include "absl/strings/str_cat.h"
#include "core/grpc/drone_metadata.h"
#include "predrecon/v1/planner.grpc.pb.h"
#include "predrecon/v1/spm.grpc.pb.h"
#include "server/server.h"

namespace predrecon::client {
namespace {

absl::Status FromGrpc(const grpc::Status& s, const std::string& what) {
  if (s.ok()) return absl::OkStatus();
  return absl::Status(static_cast<absl::StatusCode>(s.error_code()), absl::StrCat(what, ": ", s.error_message()));
}

void SetDeadline(grpc::ClientContext* context, absl::Duration timeout) {
  context->set_deadline(std::chrono::system_clock::now() +
                        std::chrono::microseconds(absl::ToInt64Microseconds(timeout)));
}

absl::StatusOr<std::shared_ptr<grpc::Channel>> ConnectRemote(const std::string& service, const std::string& address,
                                                             const ServiceOptions& options) {
  grpc::ChannelArguments args;
  args.SetMaxSendMessageSize(options.max_message_bytes);
  args.SetMaxReceiveMessageSize(options.max_message_bytes);
  auto creds = MakeChannelCredentials(options.security);
  if (!creds.ok()) return creds.status();
  auto channel = grpc::CreateCustomChannel(address, *creds, args);
  if (channel == nullptr) return absl::InvalidArgumentError(absl::StrCat("--", service, "=", address, ": not a gRPC target"));
  const auto deadline = std::chrono::system_clock::now() +
                        std::chrono::microseconds(absl::ToInt64Microseconds(options.connect_timeout));
  if (!channel->WaitForConnected(deadline)) {
    return absl::UnavailableError(absl::StrCat("the ", service, " service at ", address, " is unreachable (no connection within ",
                                               absl::FormatDuration(options.connect_timeout),
                                               "); is predrecon-server running there?"));
  }
  return channel;
}

}  // namespace

struct MissionServices::Impl {
  std::unique_ptr<PredreconServer> server;  // the embedded services, if any
  std::unique_ptr<v1::SurfacePrediction::Stub> spm;
  std::unique_ptr<v1::Planner::Stub> planner;
  std::string planner_endpoint, spm_endpoint;
};

MissionServices::MissionServices(std::unique_ptr<Impl> impl) : impl_(std::move(impl)) {}

MissionServices::~MissionServices() {
  if (impl_ && impl_->server) impl_->server->Shutdown(absl::Seconds(1));
}

absl::StatusOr<std::unique_ptr<MissionServices>> MissionServices::Connect(const ServiceOptions& options) {
  auto impl = std::make_unique<Impl>();
  const bool embed_planner = options.planner_address.empty();
  const bool embed_spm = options.spm_address.empty();
  std::shared_ptr<grpc::Channel> local;
  if (embed_planner || embed_spm) {
    ServerOptions server_options;
    server_options.listen = "127.0.0.1:0";  // in-process calls skip it; the port is loopback only
    server_options.enable_planner = embed_planner;
    server_options.enable_spm = embed_spm;
    server_options.max_receive_message_bytes = options.max_message_bytes;
    server_options.max_send_message_bytes = options.max_message_bytes;
    ServerBackends backends;
    backends.predictor = options.predictor;
    backends.planner = options.planner;
    auto server = PredreconServer::Start(server_options, backends);
    if (!server.ok()) return server.status();
    impl->server = std::move(*server);
    local = impl->server->InProcessChannel();
  }
  std::shared_ptr<grpc::Channel> planner_channel = local, spm_channel = local;
  if (!embed_planner) {
    auto c = ConnectRemote("planner", options.planner_address, options);
    if (!c.ok()) return c.status();
    planner_channel = *c;
  }
  if (!embed_spm) {
    if (options.spm_address == options.planner_address) {
      spm_channel = planner_channel;
    } else {
      auto c = ConnectRemote("spm", options.spm_address, options);
      if (!c.ok()) return c.status();
      spm_channel = *c;
    }
  }
  impl->planner = v1::Planner::NewStub(planner_channel);
  impl->spm = v1::SurfacePrediction::NewStub(spm_channel);
  impl->planner_endpoint = embed_planner ? "embedded" : options.planner_address;
  impl->spm_endpoint = embed_spm ? "embedded" : options.spm_address;
  return std::unique_ptr<MissionServices>(new MissionServices(std::move(impl)));
}

absl::StatusOr<v1::PredictResponse> MissionServices::Predict(const v1::PredictRequest& request,
                                                             absl::Duration timeout) {
  grpc::ClientContext context;
  SetDeadline(&context, timeout);
  if (DroneIdFitsMetadata(request.drone_id())) context.AddMetadata(kDroneIdMetadataKey, request.drone_id());
  v1::PredictResponse response;
  const grpc::Status s = impl_->spm->Predict(&context, request, &response);
  if (!s.ok()) return FromGrpc(s, "SurfacePrediction.Predict");
  return response;
}

absl::StatusOr<v1::PlanResponse> MissionServices::Plan(const v1::PlanRequest& request, absl::Duration timeout) {
  grpc::ClientContext context;
  SetDeadline(&context, timeout);
  if (DroneIdFitsMetadata(request.drone_id())) context.AddMetadata(kDroneIdMetadataKey, request.drone_id());
  v1::PlanResponse response;
  const grpc::Status s = impl_->planner->Plan(&context, request, &response);
  if (!s.ok()) return FromGrpc(s, "Planner.Plan");
  return response;
}

const std::string& MissionServices::planner_endpoint() const { return impl_->planner_endpoint; }
const std::string& MissionServices::spm_endpoint() const { return impl_->spm_endpoint; }

}  // namespace predrecon::client
