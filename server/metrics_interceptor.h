// A gRPC server interceptor that feeds RpcMetrics (metrics.h) from every
// call: started when the call begins, handled with its status code and
// time when the status goes out (or CANCELLED if the call ends without one).
//
// Thread-safety: the factory and its interceptors may be used from any thread.
#pragma once

#include <memory>

#include <grpcpp/support/server_interceptor.h>

#include "server/metrics.h"

namespace predrecon {

// `metrics` is borrowed and must outlive the server the factory is given to.
std::unique_ptr<grpc::experimental::ServerInterceptorFactoryInterface> MakeMetricsInterceptorFactory(
    RpcMetrics* metrics);

}  // namespace predrecon
