#include "eval/recon/report_json.h"

#include <filesystem>
#include <fstream>

#include <gtest/gtest.h>

#include "tests/support/sanitizers.h"

namespace predrecon::recon {
namespace {

std::string TempFile(const std::string& name, const std::string& text) {
  const std::string path = ::testing::TempDir() + "/report_json_test_" + name;
  std::ofstream(path) << text;
  return path;
}

TEST(ReportJsonTest, MergesAnObjectAndReadsItBack) {
  SKIP_STRUCT_CHECKS_UNDER_TSAN();  // MergeIntoJsonFile works on a Struct's map
  const std::string report = TempFile("report.json", R"({"scene": "palace", "coverage": 0.8, "completed": true})");
  google::protobuf::Struct scores;
  (*scores.mutable_fields())["f_score"].set_number_value(0.75);
  ASSERT_TRUE(MergeIntoJsonFile(report, "reconstruction", scores).ok());
  (*scores.mutable_fields())["f_score"].set_number_value(0.5);  // replaces, not appends
  ASSERT_TRUE(MergeIntoJsonFile(report, "reconstruction", scores).ok());
  auto back = ReadJsonObject(report);
  ASSERT_TRUE(back.ok()) << back.status();
  EXPECT_EQ(StringAt(*back, "scene", ""), "palace");
  EXPECT_DOUBLE_EQ(NumberAt(*back, "coverage", -1), 0.8);
  EXPECT_DOUBLE_EQ(NumberAt(*back, "completed", -1), 1.0);
  EXPECT_DOUBLE_EQ(NumberAt(*back, "reconstruction.f_score", -1), 0.5);
  EXPECT_DOUBLE_EQ(NumberAt(*back, "reconstruction.recall", -1), -1) << "missing: the fallback";
  EXPECT_DOUBLE_EQ(NumberAt(*back, "scene.f_score", -1), -1) << "not an object: the fallback";
  EXPECT_FALSE(std::filesystem::exists(report + ".tmp"));
}

TEST(ReportJsonTest, ClearErrors) {
  EXPECT_EQ(ReadJsonObject(::testing::TempDir() + "/no_such_report.json").status().code(), absl::StatusCode::kNotFound);
  const std::string bad = TempFile("bad.json", "{\"scene\": ");
  const auto parsed = ReadJsonObject(bad);
  EXPECT_EQ(parsed.status().code(), absl::StatusCode::kInvalidArgument);
  EXPECT_NE(parsed.status().message().find(bad), std::string::npos) << parsed.status();
  EXPECT_FALSE(MergeIntoJsonFile(bad, "x", google::protobuf::Struct()).ok());
}

}  // namespace
}  // namespace predrecon::recon
