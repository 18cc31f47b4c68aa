#include "core/mission_config.h"

#include <cmath>
#include <fstream>
#include <sstream>

#include <google/protobuf/io/tokenizer.h>
#include <google/protobuf/text_format.h>

#include "absl/strings/str_cat.h"
#include "core/status_macros.h"
#include "core/validation.h"

namespace predrecon {
namespace {

constexpr double kDeg = M_PI / 180.0;

void SetCamera(v1::CameraModel* c, int w, int h, double hfov_deg, double vfov_deg) {
  c->set_width_px(w);
  c->set_height_px(h);
  c->set_hfov_rad(hfov_deg * kDeg);
  c->set_vfov_rad(vfov_deg * kDeg);
  c->set_min_range_m(0.25);
  c->set_max_range_m(11.0);
  c->set_pitch_rad(0.0);
}

class CollectErrors : public google::protobuf::io::ErrorCollector {
 public:
  void AddError(int line, int column, const std::string& message) override {
    if (first_.empty()) first_ = absl::StrCat("line ", line + 1, ", column ", column + 1, ": ", message);
  }
  const std::string& first() const { return first_; }

 private:
  std::string first_;
};

}  // namespace

v1::MissionConfig DefaultMissionConfig() {
  v1::MissionConfig config;
  SetCamera(config.mutable_capture_camera(), 1280, 720, 80.0, 60.0);
  SetCamera(config.mutable_depth_camera(), 640, 480, 60.0, 46.8);
  config.mutable_limits()->set_max_velocity_mps(0.85);
  config.mutable_limits()->set_max_acceleration_mps2(1.0);
  config.mutable_limits()->set_max_yaw_rate_radps(0.5);
  auto* target = config.mutable_target_bounds();
  target->mutable_min_m()->set_x(-7.5);
  target->mutable_min_m()->set_y(-12.5);
  target->mutable_min_m()->set_z(0.0);
  target->mutable_max_m()->set_x(7.5);
  target->mutable_max_m()->set_y(12.5);
  target->mutable_max_m()->set_z(14.0);
  auto* flight = config.mutable_flight_bounds();
  flight->mutable_min_m()->set_x(-22.5);
  flight->mutable_min_m()->set_y(-22.5);
  flight->mutable_min_m()->set_z(0.0);
  flight->mutable_max_m()->set_x(22.5);
  flight->mutable_max_m()->set_y(22.5);
  flight->mutable_max_m()->set_z(23.0);
  config.set_safety_margin_m(0.5);
  config.set_min_height_m(1.0);
  config.set_ground_height_m(0.0);
  return config;
}

absl::StatusOr<v1::MissionConfig> ParseMissionConfig(const std::string& text, const v1::MissionConfig& base) {
  v1::MissionConfig parsed;
  google::protobuf::TextFormat::Parser parser;
  CollectErrors errors;
  parser.RecordErrorsTo(&errors);
  if (!parser.ParseFromString(text, &parsed)) {
    return absl::InvalidArgumentError(absl::StrCat("mission config: ", errors.first()));
  }
  v1::MissionConfig config = base;
  config.MergeFrom(parsed);
  RETURN_IF_ERROR(ValidateMissionConfig(config, "config"));
  return config;
}

absl::StatusOr<v1::MissionConfig> LoadMissionConfig(const std::string& path, const v1::MissionConfig& base) {
  std::ifstream in(path);
  if (!in) return absl::NotFoundError(absl::StrCat("cannot read mission config ", path));
  std::stringstream text;
  text << in.rdbuf();
  auto config = ParseMissionConfig(text.str(), base);
  if (!config.ok()) {
    return absl::Status(config.status().code(), absl::StrCat(path, ": ", config.status().message()));
  }
  return config;
}

}  // namespace predrecon
