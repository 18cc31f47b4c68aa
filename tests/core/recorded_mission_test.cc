#include "core/recorded_mission.h"

#include <cstdio>
#include <filesystem>
#include <fstream>

#include <gmock/gmock.h>
#include <gtest/gtest.h>

#include "tests/support/requests.h"

namespace predrecon {
namespace {

using ::testing::HasSubstr;

std::string TempPath(const std::string& name) {
  return (std::filesystem::path(::testing::TempDir()) / name).string();
}

v1::RecordedMissionHeader Header() {
  v1::RecordedMissionHeader h;
  h.set_drone_id("drone-1");
  h.set_scene("palace");
  h.set_method("ours");
  *h.mutable_config() = testing::ValidPlanRequest().config();
  return h;
}

v1::RecordedPlanningCycle Cycle(int i) {
  v1::RecordedPlanningCycle c;
  c.set_cycle(i);
  c.set_time_s(0.5 * i);
  c.mutable_true_pose()->mutable_position_m()->set_x(i);
  *c.mutable_plan_request() = testing::ValidPlanRequest();
  c.mutable_plan_request()->set_request_id("cycle-" + std::to_string(i));
  *c.mutable_predict_request() = testing::ValidPredictRequest();
  c.set_plan_latency_ms(12.5);
  return c;
}

TEST(RecordedMissionTest, WriteThenReadBack) {
  const std::string path = TempPath("round_trip.prmission");
  {
    auto writer = RecordedMissionWriter::Create(path, Header());
    ASSERT_TRUE(writer.ok()) << writer.status();
    for (int i = 0; i < 5; ++i) ASSERT_TRUE((*writer)->Append(Cycle(i)).ok());
    EXPECT_EQ((*writer)->cycles_written(), 5u);
    ASSERT_TRUE((*writer)->Close().ok());
  }
  auto reader = RecordedMissionReader::Open(path);
  ASSERT_TRUE(reader.ok()) << reader.status();
  EXPECT_EQ((*reader)->header().scene(), "palace");
  EXPECT_EQ((*reader)->header().format_version(), 1u);
  v1::RecordedPlanningCycle cycle;
  for (int i = 0; i < 5; ++i) {
    auto got = (*reader)->Next(&cycle);
    ASSERT_TRUE(got.ok()) << got.status();
    ASSERT_TRUE(*got);
    EXPECT_EQ(cycle.SerializeAsString(), Cycle(i).SerializeAsString());
  }
  auto end = (*reader)->Next(&cycle);
  ASSERT_TRUE(end.ok());
  EXPECT_FALSE(*end);
}

// A plan's prediction equal to the predict response's is written once and
// read back in place; one that differs is kept as it is.
TEST(RecordedMissionTest, APlansPredictionIsWrittenOnceWhenItIsThePredictedOne) {
  const std::string path = TempPath("prediction_once.prmission");
  v1::RecordedPlanningCycle same = Cycle(0), differs = Cycle(1);
  *same.mutable_predict_response()->mutable_predicted_surface() = testing::LineCloud(2000, true);
  *same.mutable_plan_request()->mutable_predicted_surface() = testing::LineCloud(2000, true);
  *differs.mutable_predict_response()->mutable_predicted_surface() = testing::LineCloud(2000, true);
  *differs.mutable_plan_request()->mutable_predicted_surface() = testing::LineCloud(1999, true);
  {
    auto writer = RecordedMissionWriter::Create(path, Header());
    ASSERT_TRUE(writer.ok()) << writer.status();
    ASSERT_TRUE((*writer)->Append(same).ok());
    ASSERT_TRUE((*writer)->Append(differs).ok());
    ASSERT_TRUE((*writer)->Close().ok());
  }
  const auto bytes = std::filesystem::file_size(path);
  // One cloud of 2000 points with normals (48 kB) less than the two cycles.
  EXPECT_LT(bytes, static_cast<std::uintmax_t>(same.ByteSizeLong() + differs.ByteSizeLong() - 40000));
  auto reader = RecordedMissionReader::Open(path);
  ASSERT_TRUE(reader.ok()) << reader.status();
  v1::RecordedPlanningCycle cycle;
  ASSERT_TRUE(*(*reader)->Next(&cycle));
  EXPECT_EQ(cycle.SerializeAsString(), same.SerializeAsString());
  ASSERT_TRUE(*(*reader)->Next(&cycle));
  EXPECT_EQ(cycle.SerializeAsString(), differs.SerializeAsString());
}

TEST(RecordedMissionTest, TruncatedLastRecordIsReportedAndEarlierOnesKept) {
  const std::string path = TempPath("truncated.prmission");
  {
    auto writer = RecordedMissionWriter::Create(path, Header());
    ASSERT_TRUE(writer.ok());
    ASSERT_TRUE((*writer)->Append(Cycle(0)).ok());
    ASSERT_TRUE((*writer)->Append(Cycle(1)).ok());
  }
  std::filesystem::resize_file(path, std::filesystem::file_size(path) - 10);
  auto reader = RecordedMissionReader::Open(path);
  ASSERT_TRUE(reader.ok());
  v1::RecordedPlanningCycle cycle;
  auto first = (*reader)->Next(&cycle);
  ASSERT_TRUE(first.ok() && *first);
  EXPECT_EQ(cycle.cycle(), 0u);
  auto second = (*reader)->Next(&cycle);
  ASSERT_FALSE(second.ok());
  EXPECT_EQ(second.status().code(), absl::StatusCode::kDataLoss);
  EXPECT_THAT(second.status().message(), HasSubstr("record 2"));
}

// predrecon-fly --resume: a recording cut short mid-record goes on after its
// last whole cycle; the torn record is gone and the file reads to its end.
TEST(RecordedMissionTest, ResumeKeepsTheWholeCyclesAndAppendsAfterThem) {
  const std::string path = TempPath("resumed.prmission");
  {
    auto writer = RecordedMissionWriter::Create(path, Header());
    ASSERT_TRUE(writer.ok());
    for (int i = 0; i < 3; ++i) ASSERT_TRUE((*writer)->Append(Cycle(i)).ok());
  }
  std::filesystem::resize_file(path, std::filesystem::file_size(path) - 10);  // cycle 2 torn
  v1::RecordedMissionHeader header;
  std::vector<v1::RecordedPlanningCycle> kept;
  {
    auto writer = RecordedMissionWriter::Resume(path, &header, &kept);
    ASSERT_TRUE(writer.ok()) << writer.status();
    EXPECT_EQ(header.scene(), "palace");
    ASSERT_EQ(kept.size(), 2u);
    EXPECT_EQ(kept[1].SerializeAsString(), Cycle(1).SerializeAsString());
    ASSERT_TRUE((*writer)->Append(Cycle(7)).ok());
    ASSERT_TRUE((*writer)->Close().ok());
  }
  EXPECT_FALSE(std::filesystem::exists(path + ".resume"));
  auto mission = ReadRecordedMission(path);
  ASSERT_TRUE(mission.ok()) << mission.status();
  EXPECT_TRUE(mission->truncated.ok()) << mission->truncated;
  ASSERT_EQ(mission->cycles.size(), 3u);
  EXPECT_EQ(mission->cycles[0].cycle(), 0u);
  EXPECT_EQ(mission->cycles[1].cycle(), 1u);
  EXPECT_EQ(mission->cycles[2].cycle(), 7u);
  std::vector<v1::RecordedPlanningCycle> none;
  EXPECT_EQ(RecordedMissionWriter::Resume(TempPath("no_such.prmission"), &header, &none).status().code(),
            absl::StatusCode::kNotFound);
}

TEST(RecordedMissionTest, NotARecordingIsRejected) {
  const std::string path = TempPath("garbage.prmission");
  {
    std::ofstream out(path, std::ios::binary);
    out << "this is not a recorded mission at all";
  }
  auto reader = RecordedMissionReader::Open(path);
  ASSERT_FALSE(reader.ok());
  EXPECT_EQ(reader.status().code(), absl::StatusCode::kDataLoss);
  EXPECT_EQ(RecordedMissionReader::Open(TempPath("missing.prmission")).status().code(),
            absl::StatusCode::kNotFound);
}

TEST(RecordedMissionTest, EmptyFileHasNoHeader) {
  const std::string path = TempPath("empty.prmission");
  { std::ofstream out(path, std::ios::binary); }
  auto reader = RecordedMissionReader::Open(path);
  ASSERT_FALSE(reader.ok());
  EXPECT_THAT(reader.status().message(), HasSubstr("no header"));
}

TEST(RecordedMissionTest, ReadRecordedMissionReadsAllOrAtMostMaxCycles) {
  const std::string path = TempPath("whole.prmission");
  {
    auto writer = RecordedMissionWriter::Create(path, Header());
    ASSERT_TRUE(writer.ok());
    for (int i = 0; i < 4; ++i) ASSERT_TRUE((*writer)->Append(Cycle(i)).ok());
  }
  auto all = ReadRecordedMission(path);
  ASSERT_TRUE(all.ok()) << all.status();
  EXPECT_EQ(all->header.scene(), "palace");
  ASSERT_EQ(all->cycles.size(), 4u);
  EXPECT_EQ(all->cycles[3].plan_request().request_id(), "cycle-3");
  EXPECT_TRUE(all->truncated.ok());
  auto two = ReadRecordedMission(path, 2);
  ASSERT_TRUE(two.ok());
  EXPECT_EQ(two->cycles.size(), 2u);
  EXPECT_EQ(ReadRecordedMission(TempPath("missing.prmission")).status().code(), absl::StatusCode::kNotFound);
}

TEST(RecordedMissionTest, ReadRecordedMissionKeepsCyclesBeforeATruncationAndRejectsNone) {
  const std::string path = TempPath("whole_truncated.prmission");
  {
    auto writer = RecordedMissionWriter::Create(path, Header());
    ASSERT_TRUE(writer.ok());
    ASSERT_TRUE((*writer)->Append(Cycle(0)).ok());
    ASSERT_TRUE((*writer)->Append(Cycle(1)).ok());
  }
  std::filesystem::resize_file(path, std::filesystem::file_size(path) - 10);
  auto got = ReadRecordedMission(path);
  ASSERT_TRUE(got.ok()) << got.status();
  EXPECT_EQ(got->cycles.size(), 1u);
  EXPECT_EQ(got->truncated.code(), absl::StatusCode::kDataLoss);

  const std::string empty = TempPath("header_only.prmission");
  { ASSERT_TRUE(RecordedMissionWriter::Create(empty, Header()).ok()); }
  auto none = ReadRecordedMission(empty);
  EXPECT_EQ(none.status().code(), absl::StatusCode::kFailedPrecondition);
  EXPECT_THAT(none.status().message(), HasSubstr("no planning cycles"));
}

}  // namespace
}  // namespace predrecon
