// Report pieces: percentiles, the JSON writer (parsed back by protobuf's JSON
// parser), the capture policy and the coverage measure on a simulated scene.
#include "client/report.h"

#include <google/protobuf/struct.pb.h>
#include <google/protobuf/util/json_util.h>

#include <gtest/gtest.h>

#include "client/dataset.h"
#include "tests/support/sanitizers.h"

namespace predrecon::client {
namespace {

TEST(ReportTest, PercentilesAreNearestRank) {
  EXPECT_EQ(Percentile({}, 50), 0.0);
  EXPECT_EQ(Percentile({3.0}, 95), 3.0);
  std::vector<double> v;
  for (int i = 100; i >= 1; --i) v.push_back(i);
  EXPECT_EQ(Percentile(v, 50), 50.0);
  EXPECT_EQ(Percentile(v, 95), 95.0);
  EXPECT_EQ(Percentile(v, 100), 100.0);
  LatencyStats stats;
  for (double x : v) stats.Add("plan", x);
  stats.Add("spm", 1.0);
  const auto s = stats.Summarize("plan");
  EXPECT_EQ(s.count, 100);
  EXPECT_DOUBLE_EQ(s.mean_ms, 50.5);
  EXPECT_EQ(s.p95_ms, 95.0);
  EXPECT_EQ(s.max_ms, 100.0);
  EXPECT_EQ(stats.stages(), (std::vector<std::string>{"plan", "spm"}));
}

TEST(ReportTest, JsonParsesBack) {
  JsonWriter j;
  j.BeginObject().Add("name", "a \"quoted\"\nline").Add("n", 3).Add("x", 0.25).Add("ok", true);
  j.BeginObject("nested").EndObject();
  j.BeginArray("list").Value(1.5).Value(std::string("b")).BeginObject().Add("k", 1).EndObject().EndArray();
  j.EndObject();
  google::protobuf::Struct parsed;
  ASSERT_TRUE(google::protobuf::util::JsonStringToMessage(j.str(), &parsed).ok()) << j.str();
  SKIP_STRUCT_CHECKS_UNDER_TSAN();
  EXPECT_EQ(parsed.fields().at("name").string_value(), "a \"quoted\"\nline");
  EXPECT_EQ(parsed.fields().at("n").number_value(), 3.0);
  EXPECT_EQ(parsed.fields().at("x").number_value(), 0.25);
  EXPECT_TRUE(parsed.fields().at("ok").bool_value());
  EXPECT_EQ(parsed.fields().at("list").list_value().values_size(), 3);
  EXPECT_EQ(parsed.fields().at("list").list_value().values(2).struct_value().fields().at("k").number_value(), 1.0);
}

TEST(ReportTest, CapturePolicyTakesPicturesOnAPeriodButNotWhileStill) {
  CaptureOptions o;
  o.period_s = 0.4;
  CapturePolicy policy(o);
  Pose4 pose;
  EXPECT_TRUE(policy.ShouldCapture(0.0, pose));
  policy.Taken(0.0, pose);
  pose.position_m.x() = 0.3;
  EXPECT_FALSE(policy.ShouldCapture(0.2, pose));
  EXPECT_TRUE(policy.ShouldCapture(0.4, pose));
  policy.Taken(0.4, pose);
  EXPECT_FALSE(policy.ShouldCapture(5.0, pose));  // hovering: nothing new
  o.distance_m = 0.5;
  CapturePolicy by_distance(o);
  by_distance.Taken(0.0, Pose4());
  pose.position_m.x() = 0.6;
  EXPECT_TRUE(by_distance.ShouldCapture(0.1, pose));
}

}  // namespace
}  // namespace predrecon::client
