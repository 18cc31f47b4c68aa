#include "server/metrics_interceptor.h"

#include <chrono>
#include <string>

#include <grpcpp/support/interceptor.h>

namespace predrecon {
namespace {

class MetricsInterceptor final : public grpc::experimental::Interceptor {
 public:
  MetricsInterceptor(RpcMetrics* metrics, std::string method)
      : metrics_(metrics),
        method_(std::move(method)),
        kind_(method_ == "/predrecon.v1.Planner/Plan"                 ? Kind::kPlan
              : method_ == "/predrecon.v1.SurfacePrediction/Predict" ? Kind::kPredict
                                                                      : Kind::kOther),
        start_(std::chrono::steady_clock::now()) {
    metrics_->Started(method_);
  }
  ~MetricsInterceptor() override {
    if (!handled_) Handle(static_cast<int>(grpc::StatusCode::CANCELLED));
  }

  void Intercept(grpc::experimental::InterceptorBatchMethods* methods) override {
    // The response in its unserialised form (the services are synchronous,
    // so gRPC serialises after the interceptors): its timings.
    if (kind_ != Kind::kOther &&
        methods->QueryInterceptionHookPoint(grpc::experimental::InterceptionHookPoints::PRE_SEND_MESSAGE)) {
      if (const void* message = methods->GetSendMessage(); message != nullptr) {
        if (kind_ == Kind::kPlan) metrics_->ObservePlan(*static_cast<const v1::PlanResponse*>(message));
        if (kind_ == Kind::kPredict) metrics_->ObservePredict(*static_cast<const v1::PredictResponse*>(message));
      }
    }
    if (methods->QueryInterceptionHookPoint(grpc::experimental::InterceptionHookPoints::PRE_SEND_STATUS) &&
        !handled_) {
      Handle(static_cast<int>(methods->GetSendStatus().error_code()));
    }
    methods->Proceed();
  }

 private:
  void Handle(int code) {
    handled_ = true;
    metrics_->Handled(method_, code,
                      std::chrono::duration<double>(std::chrono::steady_clock::now() - start_).count());
  }

  enum class Kind { kPlan, kPredict, kOther };
  RpcMetrics* metrics_;
  std::string method_;
  Kind kind_;
  std::chrono::steady_clock::time_point start_;
  bool handled_ = false;
};

class MetricsInterceptorFactory final : public grpc::experimental::ServerInterceptorFactoryInterface {
 public:
  explicit MetricsInterceptorFactory(RpcMetrics* metrics) : metrics_(metrics) {}
  grpc::experimental::Interceptor* CreateServerInterceptor(grpc::experimental::ServerRpcInfo* info) override {
    return new MetricsInterceptor(metrics_, info->method() != nullptr ? info->method() : "unknown");
  }

 private:
  RpcMetrics* metrics_;
};

}  // namespace

std::unique_ptr<grpc::experimental::ServerInterceptorFactoryInterface> MakeMetricsInterceptorFactory(
    RpcMetrics* metrics) {
  return std::make_unique<MetricsInterceptorFactory>(metrics);
}

}  // namespace predrecon
