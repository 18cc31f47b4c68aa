// Test helpers that speak to a server as standard gRPC tools do: health
// checks (grpc.health.v1) and reflection's service list.
#pragma once

#include <grpcpp/grpcpp.h>

#include <chrono>
#include <memory>
#include <string>
#include <vector>

#include "grpc/health/v1/health.grpc.pb.h"
#include "src/proto/grpc/reflection/v1alpha/reflection.grpc.pb.h"

namespace predrecon::testing {

// The health status of `service` ("" for the whole server), or -1 when the
// call fails (the status is stored in *error when given).
inline int HealthStatus(const std::shared_ptr<grpc::Channel>& channel, const std::string& service,
                        grpc::Status* error = nullptr) {
  auto stub = grpc::health::v1::Health::NewStub(channel);
  grpc::ClientContext ctx;
  ctx.set_deadline(std::chrono::system_clock::now() + std::chrono::seconds(5));
  grpc::health::v1::HealthCheckRequest request;
  request.set_service(service);
  grpc::health::v1::HealthCheckResponse response;
  grpc::Status status = stub->Check(&ctx, request, &response);
  if (error) *error = status;
  return status.ok() ? static_cast<int>(response.status()) : -1;
}

// Services listed by server reflection; empty on failure.
inline std::vector<std::string> ReflectedServices(const std::shared_ptr<grpc::Channel>& channel) {
  using grpc::reflection::v1alpha::ServerReflection;
  using grpc::reflection::v1alpha::ServerReflectionRequest;
  using grpc::reflection::v1alpha::ServerReflectionResponse;
  auto stub = ServerReflection::NewStub(channel);
  grpc::ClientContext ctx;
  ctx.set_deadline(std::chrono::system_clock::now() + std::chrono::seconds(5));
  auto stream = stub->ServerReflectionInfo(&ctx);
  ServerReflectionRequest request;
  request.set_list_services("");
  std::vector<std::string> names;
  if (!stream->Write(request)) return names;
  stream->WritesDone();
  ServerReflectionResponse response;
  while (stream->Read(&response)) {
    for (const auto& s : response.list_services_response().service()) names.push_back(s.name());
  }
  stream->Finish();
  return names;
}

// Whether reflection can serve the file that defines `symbol`.
inline bool ReflectionKnowsSymbol(const std::shared_ptr<grpc::Channel>& channel, const std::string& symbol) {
  using grpc::reflection::v1alpha::ServerReflection;
  auto stub = ServerReflection::NewStub(channel);
  grpc::ClientContext ctx;
  ctx.set_deadline(std::chrono::system_clock::now() + std::chrono::seconds(5));
  auto stream = stub->ServerReflectionInfo(&ctx);
  grpc::reflection::v1alpha::ServerReflectionRequest request;
  request.set_file_containing_symbol(symbol);
  if (!stream->Write(request)) return false;
  stream->WritesDone();
  grpc::reflection::v1alpha::ServerReflectionResponse response;
  bool found = false;
  while (stream->Read(&response)) {
    found |= response.has_file_descriptor_response() &&
             response.file_descriptor_response().file_descriptor_proto_size() > 0;
  }
  stream->Finish();
  return found;
}

}  // namespace predrecon::testing
