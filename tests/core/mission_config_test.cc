#include "core/mission_config.h"

#include <google/protobuf/text_format.h>
#include <google/protobuf/util/message_differencer.h>

#include <gmock/gmock.h>
#include <gtest/gtest.h>

#include "core/validation.h"

namespace predrecon {
namespace {

using ::testing::HasSubstr;

TEST(MissionConfigTest, DefaultsValidate) {
  EXPECT_TRUE(ValidateMissionConfig(DefaultMissionConfig(), "config").ok());
  EXPECT_NEAR(DefaultMissionConfig().limits().max_velocity_mps(), 0.85, 1e-12);
  EXPECT_NEAR(DefaultMissionConfig().limits().max_yaw_rate_radps(), 0.5, 1e-12);
}

TEST(MissionConfigTest, ShippedFileEqualsDefaults) {
  // Parsed onto an empty base, so every field must come from the file.
  auto config = LoadMissionConfig(PREDRECON_SOURCE_DIR "/deploy/configs/mission_default.textproto",
                                  v1::MissionConfig());
  ASSERT_TRUE(config.ok()) << config.status();
  google::protobuf::util::MessageDifferencer diff;
  diff.set_float_comparison(google::protobuf::util::MessageDifferencer::APPROXIMATE);
  std::string report;
  diff.ReportDifferencesToString(&report);
  EXPECT_TRUE(diff.Compare(*config, DefaultMissionConfig())) << report;
}

TEST(MissionConfigTest, TextRoundTrip) {
  std::string text;
  ASSERT_TRUE(google::protobuf::TextFormat::PrintToString(DefaultMissionConfig(), &text));
  auto back = ParseMissionConfig(text, v1::MissionConfig());
  ASSERT_TRUE(back.ok()) << back.status();
  EXPECT_EQ(back->SerializeAsString(), DefaultMissionConfig().SerializeAsString());
}

TEST(MissionConfigTest, PartialFileOverridesDefaults) {
  auto config = ParseMissionConfig("limits { max_velocity_mps: 1.5 }");
  ASSERT_TRUE(config.ok()) << config.status();
  EXPECT_EQ(config->limits().max_velocity_mps(), 1.5);
  EXPECT_EQ(config->limits().max_yaw_rate_radps(), 0.5);
  EXPECT_EQ(config->capture_camera().width_px(), 1280u);
}

TEST(MissionConfigTest, SyntaxErrorNamesTheLine) {
  auto config = ParseMissionConfig("limits {\n  max_velocity_mps: fast\n}");
  ASSERT_FALSE(config.ok());
  EXPECT_EQ(config.status().code(), absl::StatusCode::kInvalidArgument);
  EXPECT_THAT(config.status().message(), HasSubstr("line 2"));
}

TEST(MissionConfigTest, InvalidValueNamesTheField) {
  auto config = ParseMissionConfig("capture_camera { hfov_rad: 4.0 }");
  ASSERT_FALSE(config.ok());
  EXPECT_THAT(config.status().message(), HasSubstr("config.capture_camera.hfov_rad"));
}

TEST(MissionConfigTest, MissingFile) {
  auto config = LoadMissionConfig("/nonexistent/mission.textproto");
  EXPECT_EQ(config.status().code(), absl::StatusCode::kNotFound);
}

}  // namespace
}  // namespace predrecon
