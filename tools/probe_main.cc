// predrecon-probe: asks a server for its health (grpc.health.v1) and its
// services (reflection), as an orchestrator's probe or an operator would.
//
//   predrecon-probe --target=127.0.0.1:50051            health of every service
//   predrecon-probe --target=HOST:PORT --service=predrecon.v1.Planner
//   predrecon-probe --target=HOST:PORT --list           services by reflection
//
// Exit status: 0 all asked services SERVING, 1 some not serving or unknown,
// 2 the server could not be reached in time.
#include <grpcpp/grpcpp.h>

#include <iostream>

#include "absl/flags/flag.h"
#include "absl/strings/str_split.h"
#include "core/cli.h"
#include "grpc/health/v1/health.grpc.pb.h"
#include "src/proto/grpc/reflection/v1alpha/reflection.grpc.pb.h"

ABSL_FLAG(std::string, target, "127.0.0.1:50051", "server address, HOST:PORT");
ABSL_FLAG(std::string, service, "",
          "comma-separated services to check; empty: the server itself and every predrecon service");
ABSL_FLAG(bool, list, false, "list the server's services through reflection and exit");
ABSL_FLAG(double, timeout_s, 5.0, "deadline of each call, seconds");

namespace {

std::chrono::system_clock::time_point Deadline() {
  return std::chrono::system_clock::now() +
         std::chrono::milliseconds(static_cast<int64_t>(absl::GetFlag(FLAGS_timeout_s) * 1000));
}

bool ListServices(const std::shared_ptr<grpc::Channel>& channel, std::vector<std::string>* names,
                  grpc::Status* status) {
  auto stub = grpc::reflection::v1alpha::ServerReflection::NewStub(channel);
  grpc::ClientContext ctx;
  ctx.set_deadline(Deadline());
  auto stream = stub->ServerReflectionInfo(&ctx);
  grpc::reflection::v1alpha::ServerReflectionRequest request;
  request.set_list_services("");
  stream->Write(request);
  stream->WritesDone();
  grpc::reflection::v1alpha::ServerReflectionResponse response;
  while (stream->Read(&response)) {
    for (const auto& s : response.list_services_response().service()) names->push_back(s.name());
  }
  *status = stream->Finish();
  return status->ok();
}

}  // namespace

int main(int argc, char** argv) {
  predrecon::ParseCommandLine(argc, argv,
                              "Checks a predrecon-server's health and lists its services.\n"
                              "Usage: predrecon-probe --target=HOST:PORT [--service=NAME,...] [--list]",
                              "tools/probe_main.cc");

  auto channel = grpc::CreateChannel(absl::GetFlag(FLAGS_target), grpc::InsecureChannelCredentials());
  if (!channel->WaitForConnected(Deadline())) {
    std::cerr << "predrecon-probe: cannot reach " << absl::GetFlag(FLAGS_target) << "\n";
    return 2;
  }
  if (absl::GetFlag(FLAGS_list)) {
    std::vector<std::string> names;
    grpc::Status status;
    if (!ListServices(channel, &names, &status)) {
      std::cerr << "predrecon-probe: reflection failed: " << status.error_message() << "\n";
      return 2;
    }
    for (const auto& n : names) std::cout << n << "\n";
    return 0;
  }

  std::vector<std::string> services;
  const std::string asked = absl::GetFlag(FLAGS_service);
  if (asked.empty()) {
    services = {"", "predrecon.v1.SurfacePrediction", "predrecon.v1.Planner"};
  } else {
    services = absl::StrSplit(asked, ',', absl::SkipWhitespace());
  }
  auto stub = grpc::health::v1::Health::NewStub(channel);
  int rc = 0;
  for (const std::string& name : services) {
    grpc::ClientContext ctx;
    ctx.set_deadline(Deadline());
    grpc::health::v1::HealthCheckRequest request;
    request.set_service(name);
    grpc::health::v1::HealthCheckResponse response;
    const grpc::Status status = stub->Check(&ctx, request, &response);
    const std::string label = name.empty() ? "(server)" : name;
    if (!status.ok()) {
      std::cout << label << " " << (status.error_code() == grpc::StatusCode::NOT_FOUND ? "NOT_HOSTED" : "ERROR")
                << " " << status.error_message() << "\n";
      // A service this server does not host is only a failure when it was asked for by name.
      if (!asked.empty() || status.error_code() != grpc::StatusCode::NOT_FOUND) rc = std::max(rc, 1);
      if (status.error_code() == grpc::StatusCode::DEADLINE_EXCEEDED ||
          status.error_code() == grpc::StatusCode::UNAVAILABLE) {
        rc = 2;
      }
      continue;
    }
    std::cout << label << " " << grpc::health::v1::HealthCheckResponse::ServingStatus_Name(response.status())
              << "\n";
    if (response.status() != grpc::health::v1::HealthCheckResponse::SERVING) rc = std::max(rc, 1);
  }
  return rc;
}
