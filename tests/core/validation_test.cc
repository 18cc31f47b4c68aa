#include "core/validation.h"

#include <cmath>
#include <cstring>
#include <limits>

#include <gmock/gmock.h>
#include <gtest/gtest.h>

#include "core/proto_convert.h"
#include "tests/support/requests.h"

namespace predrecon {
namespace {

using ::testing::HasSubstr;
using ::testing::StartsWith;
using testing::ValidPlanRequest;
using testing::ValidPredictRequest;

constexpr double kNaN = std::numeric_limits<double>::quiet_NaN();
constexpr double kInf = std::numeric_limits<double>::infinity();

// Expects INVALID_ARGUMENT whose message starts with `field` and ":".
void ExpectInvalid(const absl::Status& status, const std::string& field) {
  EXPECT_EQ(status.code(), absl::StatusCode::kInvalidArgument) << status;
  EXPECT_THAT(std::string(status.message()), StartsWith(field + ":")) << status;
}

void SetFloat(std::string* bytes, std::size_t index, float value) {
  std::memcpy(bytes->data() + 4 * index, &value, 4);
}

TEST(ValidationTest, ValidRequestsPass) {
  EXPECT_TRUE(ValidatePredictRequest(ValidPredictRequest()).ok()) << ValidatePredictRequest(ValidPredictRequest());
  EXPECT_TRUE(ValidatePlanRequest(ValidPlanRequest()).ok()) << ValidatePlanRequest(ValidPlanRequest());
}

TEST(ValidationTest, NaNAndInfAnywhereAreNamed) {
  {
    auto r = ValidPlanRequest();
    r.mutable_pose()->mutable_position_m()->set_y(kNaN);
    ExpectInvalid(ValidatePlanRequest(r), "pose.position_m.y");
  }
  {
    auto r = ValidPlanRequest();
    r.mutable_pose()->set_yaw_rad(kInf);
    ExpectInvalid(ValidatePlanRequest(r), "pose.yaw_rad");
  }
  {
    auto r = ValidPlanRequest();
    r.mutable_velocity_mps()->set_z(-kInf);
    ExpectInvalid(ValidatePlanRequest(r), "velocity_mps.z");
  }
  {
    auto r = ValidPlanRequest();
    r.mutable_config()->mutable_target_bounds()->mutable_max_m()->set_x(kNaN);
    ExpectInvalid(ValidatePlanRequest(r), "config.target_bounds.max_m.x");
  }
  {
    auto r = ValidPlanRequest();
    r.mutable_config()->mutable_capture_camera()->set_hfov_rad(kNaN);
    ExpectInvalid(ValidatePlanRequest(r), "config.capture_camera.hfov_rad");
  }
  {
    auto r = ValidPlanRequest();
    r.mutable_params()->set_beta2(kInf);
    ExpectInvalid(ValidatePlanRequest(r), "params.beta2");
  }
  {
    auto r = ValidPlanRequest();
    r.set_time_s(kNaN);
    ExpectInvalid(ValidatePlanRequest(r), "time_s");
  }
  {
    auto r = ValidPlanRequest();
    r.mutable_map()->mutable_origin_m()->set_x(kNaN);
    ExpectInvalid(ValidatePlanRequest(r), "map.origin_m");
  }
}

TEST(ValidationTest, NaNInsidePointBytes) {
  auto r = ValidPredictRequest();
  SetFloat(r.mutable_partial_surface()->mutable_xyz_f32le(), 3 * 5 + 1, std::nanf(""));
  const absl::Status s = ValidatePredictRequest(r);
  ExpectInvalid(s, "partial_surface.xyz_f32le");
  EXPECT_THAT(s.message(), HasSubstr("point 5"));

  auto p = ValidPlanRequest();
  SetFloat(p.mutable_predicted_surface()->mutable_xyz_f32le(), 0, std::numeric_limits<float>::infinity());
  ExpectInvalid(ValidatePlanRequest(p), "predicted_surface.xyz_f32le");
}

// Finite but absurd coordinates are refused: they reached the planner and a
// predicted point at x = -4.58e11 m crashed the server (issue 15).
TEST(ValidationTest, CoordinatesBeyondTheWorldLimitAreNamed) {
  for (float far : {-4.58e11f, -1.0e6f, 1.0001e4f}) {
    auto p = ValidPlanRequest();
    SetFloat(p.mutable_predicted_surface()->mutable_xyz_f32le(), 3 * 7, far);
    const absl::Status s = ValidatePlanRequest(p);
    ExpectInvalid(s, "predicted_surface.xyz_f32le");
    EXPECT_THAT(s.message(), HasSubstr("point 7: x = "));
    EXPECT_THAT(s.message(), HasSubstr("world limit"));

    auto r = ValidPredictRequest();
    SetFloat(r.mutable_partial_surface()->mutable_xyz_f32le(), 3 * 2 + 2, far);
    ExpectInvalid(ValidatePredictRequest(r), "partial_surface.xyz_f32le");
  }
  auto p = ValidPlanRequest();
  SetFloat(p.mutable_predicted_surface()->mutable_xyz_f32le(), 0, 9.9e3f);
  EXPECT_TRUE(ValidatePlanRequest(p).ok());

  p = ValidPlanRequest();
  p.mutable_pose()->mutable_position_m()->set_y(-2e4);
  ExpectInvalid(ValidatePlanRequest(p), "pose.position_m.y");
  p = ValidPlanRequest();
  p.mutable_config()->mutable_flight_bounds()->mutable_max_m()->set_z(1e12);
  ExpectInvalid(ValidatePlanRequest(p), "config.flight_bounds.max_m.z");
  p = ValidPlanRequest();
  p.mutable_map()->mutable_origin_m()->set_x(-1e9);
  ExpectInvalid(ValidatePlanRequest(p), "map.origin_m");
  p = ValidPlanRequest();
  p.mutable_map()->set_resolution_m(1e7);
  ExpectInvalid(ValidatePlanRequest(p), "map.resolution_m");
  p = ValidPlanRequest();
  p.mutable_velocity_mps()->set_x(1e9);
  ExpectInvalid(ValidatePlanRequest(p), "velocity_mps");
  p = ValidPlanRequest();
  p.mutable_config()->mutable_capture_camera()->set_max_range_m(1e30);
  ExpectInvalid(ValidatePlanRequest(p), "config.capture_camera.max_range_m");
  p = ValidPlanRequest();
  p.mutable_params()->set_view_radius_max_m(1e30);
  ExpectInvalid(ValidatePlanRequest(p), "params.view_radius_max_m");
}

// The mission state comes back from a client: its targets' plan counts and
// the frontier fallback's and the coverage progress's clocks are checked like any other input.
TEST(ValidationTest, MissionStateAttemptsAndFrontierClock) {
  auto p = ValidPlanRequest();
  p.mutable_state()->add_attempts()->mutable_centroid_m()->set_x(3.0);
  p.mutable_state()->set_frontier_gain_time_s(12.0);
  EXPECT_TRUE(ValidatePlanRequest(p).ok());
  p.mutable_state()->add_attempts()->mutable_centroid_m()->set_z(-5e4);
  ExpectInvalid(ValidatePlanRequest(p), "state.attempts[1].centroid_m.z");
  p = ValidPlanRequest();
  for (int i = 0; i < 100000; ++i) p.mutable_state()->add_attempts();
  ExpectInvalid(ValidatePlanRequest(p), "state.attempts");
  p = ValidPlanRequest();
  p.mutable_state()->set_frontier_gain_time_s(std::nan(""));
  ExpectInvalid(ValidatePlanRequest(p), "state.frontier_gain_time_s");
  p = ValidPlanRequest();
  p.mutable_state()->add_views_taken()->mutable_position_m()->set_x(2.0);
  EXPECT_TRUE(ValidatePlanRequest(p).ok());
  p.mutable_state()->add_views_taken()->set_yaw_rad(std::nan(""));
  ExpectInvalid(ValidatePlanRequest(p), "state.views_taken[1].yaw_rad");
  p = ValidPlanRequest();
  for (int i = 0; i < 100000; ++i) p.mutable_state()->add_views_taken();
  ExpectInvalid(ValidatePlanRequest(p), "state.views_taken");
  p = ValidPlanRequest();
  p.mutable_state()->add_cover_views()->mutable_end_m()->set_x(1.0);
  EXPECT_TRUE(ValidatePlanRequest(p).ok());
  p.mutable_state()->add_cover_views()->mutable_start_m()->set_y(4.6e11);  // far away, as the crash's point
  ExpectInvalid(ValidatePlanRequest(p), "state.cover_views[1].start_m.y");
  p.mutable_state()->mutable_cover_views(1)->mutable_start_m()->set_y(0.0);
  p.mutable_state()->mutable_cover_views(1)->set_yaw_rad(std::nan(""));
  ExpectInvalid(ValidatePlanRequest(p), "state.cover_views[1].yaw_rad");
  p = ValidPlanRequest();
  for (int i = 0; i < 100000; ++i) p.mutable_state()->add_cover_views();
  ExpectInvalid(ValidatePlanRequest(p), "state.cover_views");
  p = ValidPlanRequest();
  p.mutable_state()->add_recent_coverage()->set_time_s(40.0);
  EXPECT_TRUE(ValidatePlanRequest(p).ok());
  p.mutable_state()->add_recent_coverage()->set_time_s(std::nan(""));
  ExpectInvalid(ValidatePlanRequest(p), "state.recent_coverage[1].time_s");
  p = ValidPlanRequest();
  for (int i = 0; i < 100000; ++i) p.mutable_state()->add_recent_coverage();
  ExpectInvalid(ValidatePlanRequest(p), "state.recent_coverage");
  p = ValidPlanRequest();
  p.mutable_state()->set_coverage_gain_time_s(std::numeric_limits<double>::infinity());
  ExpectInvalid(ValidatePlanRequest(p), "state.coverage_gain_time_s");
}

TEST(ValidationTest, NormalsMustBeUnitAndOnePerPoint) {
  auto r = ValidPlanRequest();
  SetFloat(r.mutable_predicted_surface()->mutable_normals_f32le(), 2, 3.0f);
  ExpectInvalid(ValidatePlanRequest(r), "predicted_surface.normals_f32le");
  r = ValidPlanRequest();
  r.mutable_predicted_surface()->mutable_normals_f32le()->resize(12);
  ExpectInvalid(ValidatePlanRequest(r), "predicted_surface.normals_f32le");
}

TEST(ValidationTest, ConfidencesInUnitRangeAndOnePerPoint) {
  auto r = ValidPlanRequest();
  const std::size_t n = PointCount(r.predicted_surface());
  ASSERT_GT(n, 0u);
  r.mutable_predicted_surface()->set_confidence_f32le(EncodeFloats(std::vector<float>(n, 0.5f)));
  EXPECT_TRUE(ValidatePlanRequest(r).ok()) << ValidatePlanRequest(r);
  SetFloat(r.mutable_predicted_surface()->mutable_confidence_f32le(), n - 1, 1.5f);
  ExpectInvalid(ValidatePlanRequest(r), "predicted_surface.confidence_f32le");
  SetFloat(r.mutable_predicted_surface()->mutable_confidence_f32le(), n - 1, std::nanf(""));
  ExpectInvalid(ValidatePlanRequest(r), "predicted_surface.confidence_f32le");
  r.mutable_predicted_surface()->mutable_confidence_f32le()->resize(4 * (n - 1));
  ExpectInvalid(ValidatePlanRequest(r), "predicted_surface.confidence_f32le");
  r.mutable_predicted_surface()->clear_xyz_f32le();
  r.mutable_predicted_surface()->clear_normals_f32le();
  ExpectInvalid(ValidatePlanRequest(r), "predicted_surface.confidence_f32le");
}

TEST(ValidationTest, EmptyAndOversizedClouds) {
  auto r = ValidPredictRequest();
  r.mutable_partial_surface()->clear_xyz_f32le();
  ExpectInvalid(ValidatePredictRequest(r), "partial_surface.xyz_f32le");
  r.clear_partial_surface();
  ExpectInvalid(ValidatePredictRequest(r), "partial_surface");

  RequestLimits limits;
  limits.max_points = 10;
  r = ValidPredictRequest();  // 64 points
  const absl::Status s = ValidatePredictRequest(r, limits);
  ExpectInvalid(s, "partial_surface.xyz_f32le");
  EXPECT_THAT(s.message(), HasSubstr("exceeds"));
}

TEST(ValidationTest, ByteLengthNotMultipleOf12) {
  auto r = ValidPredictRequest();
  r.mutable_partial_surface()->mutable_xyz_f32le()->append("abcd");
  ExpectInvalid(ValidatePredictRequest(r), "partial_surface.xyz_f32le");
  auto p = ValidPlanRequest();
  p.mutable_predicted_surface()->mutable_xyz_f32le()->pop_back();
  ExpectInvalid(ValidatePlanRequest(p), "predicted_surface.xyz_f32le");
}

TEST(ValidationTest, ResolutionMustBePositive) {
  for (double res : {0.0, -0.1, kNaN}) {
    auto r = ValidPlanRequest();
    r.mutable_map()->set_resolution_m(res);
    ExpectInvalid(ValidatePlanRequest(r), "map.resolution_m");
  }
}

TEST(ValidationTest, DimensionsOutOfRange) {
  auto r = ValidPlanRequest();
  r.mutable_map()->set_dim_x_vox(0);
  ExpectInvalid(ValidatePlanRequest(r), "map.dim_x_vox");
  r = ValidPlanRequest();
  r.mutable_map()->set_dim_z_vox(100000);
  ExpectInvalid(ValidatePlanRequest(r), "map.dim_z_vox");
  r = ValidPlanRequest();
  r.mutable_map()->set_dim_x_vox(4096);
  r.mutable_map()->set_dim_y_vox(4096);
  r.mutable_map()->set_dim_z_vox(4096);  // 2^36 voxels
  ExpectInvalid(ValidatePlanRequest(r), "map");
  r = ValidPlanRequest();
  r.mutable_map()->set_block_size_vox(6);
  ExpectInvalid(ValidatePlanRequest(r), "map.block_size_vox");
}

TEST(ValidationTest, CorruptedSnapshot) {
  auto r = ValidPlanRequest();
  (*r.mutable_map()->mutable_payload())[3] ^= 0x5a;
  const absl::Status s = ValidatePlanRequest(r);
  ExpectInvalid(s, "map.payload");
  EXPECT_THAT(s.message(), HasSubstr("corrupted"));
  r = ValidPlanRequest();
  r.mutable_map()->set_format_version(99);
  ExpectInvalid(ValidatePlanRequest(r), "map.format_version");
  r = ValidPlanRequest();
  r.mutable_map()->clear_payload();
  ExpectInvalid(ValidatePlanRequest(r), "map.payload");
  r = ValidPlanRequest();
  r.clear_map();
  ExpectInvalid(ValidatePlanRequest(r), "map");
}

TEST(ValidationTest, UnknownEnumValues) {
  auto r = ValidPlanRequest();
  r.set_mode(static_cast<v1::PlanMode>(42));
  ExpectInvalid(ValidatePlanRequest(r), "mode");
  r = ValidPlanRequest();
  r.mutable_map()->set_encoding(static_cast<v1::SnapshotEncoding>(7));
  ExpectInvalid(ValidatePlanRequest(r), "map.encoding");
  r = ValidPlanRequest();
  r.mutable_map()->set_encoding(v1::SNAPSHOT_ENCODING_UNSPECIFIED);
  ExpectInvalid(ValidatePlanRequest(r), "map.encoding");
}

TEST(ValidationTest, IdsAreRequiredAndBounded) {
  auto r = ValidPlanRequest();
  r.clear_drone_id();
  ExpectInvalid(ValidatePlanRequest(r), "drone_id");
  r = ValidPlanRequest();
  r.set_request_id(std::string(200, 'x'));
  ExpectInvalid(ValidatePlanRequest(r), "request_id");
  auto p = ValidPredictRequest();
  p.set_drone_id(std::string("bad\nid"));
  ExpectInvalid(ValidatePredictRequest(p), "drone_id");
}

TEST(ValidationTest, MissionConfigRanges) {
  auto r = ValidPlanRequest();
  r.mutable_config()->mutable_capture_camera()->set_width_px(0);
  ExpectInvalid(ValidatePlanRequest(r), "config.capture_camera.width_px");
  r = ValidPlanRequest();
  r.mutable_config()->mutable_depth_camera()->set_max_range_m(0.1);
  ExpectInvalid(ValidatePlanRequest(r), "config.depth_camera.max_range_m");
  r = ValidPlanRequest();
  r.mutable_config()->mutable_limits()->set_max_velocity_mps(0);
  ExpectInvalid(ValidatePlanRequest(r), "config.limits.max_velocity_mps");
  // Positive but absurd (found by fuzz_plan_request: every leg would take 1e260 s).
  r.mutable_config()->mutable_limits()->set_max_velocity_mps(1.6259748538252645e-260);
  ExpectInvalid(ValidatePlanRequest(r), "config.limits.max_velocity_mps");
  r = ValidPlanRequest();
  r.mutable_config()->mutable_limits()->set_max_acceleration_mps2(1e-300);
  ExpectInvalid(ValidatePlanRequest(r), "config.limits.max_acceleration_mps2");
  r = ValidPlanRequest();
  r.mutable_config()->mutable_limits()->set_max_yaw_rate_radps(1e9);
  ExpectInvalid(ValidatePlanRequest(r), "config.limits.max_yaw_rate_radps");
  r = ValidPlanRequest();
  r = ValidPlanRequest();
  r.mutable_config()->mutable_target_bounds()->mutable_min_m()->set_z(20);
  ExpectInvalid(ValidatePlanRequest(r), "config.target_bounds");
  r = ValidPlanRequest();
  r.mutable_config()->mutable_flight_bounds()->mutable_max_m()->set_z(5);
  ExpectInvalid(ValidatePlanRequest(r), "config.flight_bounds");
  r = ValidPlanRequest();
  r.mutable_config()->clear_limits();
  ExpectInvalid(ValidatePlanRequest(r), "config.limits");
  r = ValidPlanRequest();
  r.clear_config();
  ExpectInvalid(ValidatePlanRequest(r), "config");
}

TEST(ValidationTest, ParamOverridesInRange) {
  auto r = ValidPlanRequest();
  r.mutable_params()->set_alpha1(1.5);
  ExpectInvalid(ValidatePlanRequest(r), "params.alpha1");
  r = ValidPlanRequest();
  r.mutable_params()->set_kappa(0);
  ExpectInvalid(ValidatePlanRequest(r), "params.kappa");
  r = ValidPlanRequest();
  r.mutable_params()->set_view_radius_min_m(5);
  r.mutable_params()->set_view_radius_max_m(4);
  ExpectInvalid(ValidatePlanRequest(r), "params.view_radius_max_m");
  r = ValidPlanRequest();
  r.mutable_params()->set_max_global_clusters(0);
  ExpectInvalid(ValidatePlanRequest(r), "params.max_global_clusters");
  r = ValidPlanRequest();
  r.mutable_params()->set_min_prediction_confidence(0.5);
  EXPECT_TRUE(ValidatePlanRequest(r).ok());
  r.mutable_params()->set_min_prediction_confidence(1.5);
  ExpectInvalid(ValidatePlanRequest(r), "params.min_prediction_confidence");
  r = ValidPlanRequest();
  r.mutable_params()->set_tail_min_prediction_confidence(-0.1);
  ExpectInvalid(ValidatePlanRequest(r), "params.tail_min_prediction_confidence");
}

TEST(ValidationTest, RequiredPoseAndDirection) {
  auto r = ValidPlanRequest();
  r.clear_pose();
  ExpectInvalid(ValidatePlanRequest(r), "pose");
  r = ValidPlanRequest();
  r.mutable_last_global_direction()->set_y(1.0);  // length sqrt(2)
  ExpectInvalid(ValidatePlanRequest(r), "last_global_direction");
  r = ValidPlanRequest();
  r.clear_last_global_direction();  // zero: no previous plan
  EXPECT_TRUE(ValidatePlanRequest(r).ok());
}

TEST(ValidationTest, ExplorationNeedsNoPrediction) {
  auto r = ValidPlanRequest();
  r.clear_predicted_surface();
  r.set_mode(v1::PLAN_MODE_EXPLORATION);
  EXPECT_TRUE(ValidatePlanRequest(r).ok()) << ValidatePlanRequest(r);
}

TEST(ValidationTest, YawIsNormalisedAfterValidation) {
  const auto r = ValidPlanRequest();  // yaw 4.0 rad
  ASSERT_TRUE(ValidatePlanRequest(r).ok());
  EXPECT_NEAR(FromProto(r.pose()).yaw_rad, 4.0 - 2 * M_PI, 1e-12);
}

}  // namespace
}  // namespace predrecon
