#include "planner_service/planner.h"

namespace predrecon::planner {
namespace {

class UnavailablePlanner final : public Planner {
 public:
  explicit UnavailablePlanner(std::string reason) : reason_(std::move(reason)) {}
  absl::StatusOr<v1::PlanResponse> Plan(const PlanInput&, const StopCondition&) override {
    return absl::UnimplementedError(reason_);
  }

 private:
  std::string reason_;
};

}  // namespace

std::unique_ptr<Planner> MakeUnavailablePlanner(std::string reason) {
  return std::make_unique<UnavailablePlanner>(std::move(reason));
}

}  // namespace predrecon::planner
