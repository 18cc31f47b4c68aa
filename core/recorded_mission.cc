#include "core/recorded_mission.h"

#include "core/snapshot_codec.h"

#include <filesystem>

#include <google/protobuf/io/coded_stream.h>
#include <google/protobuf/io/zero_copy_stream_impl.h>
#include <google/protobuf/util/delimited_message_util.h>

#include "absl/strings/str_cat.h"

namespace predrecon {

absl::StatusOr<std::unique_ptr<RecordedMissionWriter>> RecordedMissionWriter::Create(
    const std::string& path, const v1::RecordedMissionHeader& header) {
  std::unique_ptr<RecordedMissionWriter> writer(new RecordedMissionWriter(path));
  writer->out_.open(path, std::ios::binary | std::ios::trunc);
  if (!writer->out_) return absl::NotFoundError(absl::StrCat("cannot create recorded mission ", path));
  v1::MissionRecord record;
  *record.mutable_header() = header;
  if (record.header().format_version() == 0) record.mutable_header()->set_format_version(1);
  absl::Status status = writer->Write(record);
  if (!status.ok()) return status;
  return writer;
}

absl::StatusOr<std::unique_ptr<RecordedMissionWriter>> RecordedMissionWriter::Resume(
    const std::string& path, v1::RecordedMissionHeader* header, std::vector<v1::RecordedPlanningCycle>* kept) {
  {
    auto reader = RecordedMissionReader::Open(path);
    if (!reader.ok()) return reader.status();
    *header = (*reader)->header();
    kept->clear();
    for (;;) {
      v1::RecordedPlanningCycle cycle;
      auto more = (*reader)->Next(&cycle);
      if (!more.ok() || !*more) break;  // a torn last record goes
      kept->push_back(std::move(cycle));
    }
  }
  const std::string temporary = path + ".resume";
  auto writer = Create(temporary, *header);
  if (!writer.ok()) return writer.status();
  for (const v1::RecordedPlanningCycle& cycle : *kept) {
    if (absl::Status s = (*writer)->Append(cycle); !s.ok()) return s;
  }
  std::error_code ec;
  std::filesystem::rename(temporary, path, ec);  // the open stream goes on in the renamed file
  if (ec) return absl::DataLossError(absl::StrCat("cannot rename ", temporary, " to ", path, ": ", ec.message()));
  (*writer)->path_ = path;
  return writer;
}

absl::Status RecordedMissionWriter::Write(const v1::MissionRecord& record) {
  if (!out_.is_open()) return absl::FailedPreconditionError(absl::StrCat(path_, ": writer is closed"));
  if (!google::protobuf::util::SerializeDelimitedToOstream(record, &out_) || !out_.flush()) {
    return absl::DataLossError(absl::StrCat("write to ", path_, " failed"));
  }
  return absl::OkStatus();
}

absl::Status RecordedMissionWriter::Append(const v1::RecordedPlanningCycle& cycle) {
  v1::MissionRecord record;
  v1::RecordedPlanningCycle& out = *record.mutable_cycle();
  out = cycle;
  // The prediction the plan used is most often the one predicted: once in the file.
  if (out.plan_request().has_predicted_surface() && out.has_predict_response() &&
      out.plan_request().predicted_surface().SerializeAsString() ==
          out.predict_response().predicted_surface().SerializeAsString()) {
    out.mutable_plan_request()->clear_predicted_surface();
    out.set_plan_prediction_is_predict_response(true);
  }
  absl::Status status = Write(record);
  if (status.ok()) ++cycles_;
  return status;
}

absl::Status RecordedMissionWriter::Close() {
  if (!out_.is_open()) return absl::OkStatus();
  out_.close();
  if (out_.fail()) return absl::DataLossError(absl::StrCat("closing ", path_, " failed"));
  return absl::OkStatus();
}

RecordedMissionWriter::~RecordedMissionWriter() { (void)Close(); }

absl::StatusOr<std::unique_ptr<RecordedMissionReader>> RecordedMissionReader::Open(const std::string& path) {
  std::unique_ptr<RecordedMissionReader> reader(new RecordedMissionReader());
  reader->path_ = path;
  reader->in_.open(path, std::ios::binary);
  if (!reader->in_) return absl::NotFoundError(absl::StrCat("cannot open recorded mission ", path));
  reader->stream_ = std::make_unique<google::protobuf::io::IstreamInputStream>(&reader->in_);
  v1::MissionRecord record;
  auto got = reader->ReadRecord(&record);
  if (!got.ok()) return got.status();
  if (!*got || !record.has_header()) {
    return absl::DataLossError(absl::StrCat(path, ": not a recorded mission (no header record)"));
  }
  if (record.header().format_version() != 1) {
    return absl::DataLossError(absl::StrCat(path, ": unsupported format_version ", record.header().format_version()));
  }
  reader->header_ = record.header();
  return reader;
}

RecordedMissionReader::~RecordedMissionReader() = default;

absl::StatusOr<bool> RecordedMissionReader::ReadRecord(v1::MissionRecord* record) {
  // Distinguish a clean end from a truncated record: peek for at least one byte.
  const void* data = nullptr;
  int size = 0;
  while (size == 0) {
    if (!stream_->Next(&data, &size)) return false;  // clean end of file
  }
  stream_->BackUp(size);
  bool clean_eof = false;
  if (!google::protobuf::util::ParseDelimitedFromZeroCopyStream(record, stream_.get(), &clean_eof)) {
    return absl::DataLossError(absl::StrCat(path_, ": record ", records_, " is truncated or corrupt"));
  }
  ++records_;
  return true;
}

absl::StatusOr<bool> RecordedMissionReader::Next(v1::RecordedPlanningCycle* cycle) {
  v1::MissionRecord record;
  auto got = ReadRecord(&record);
  if (!got.ok() || !*got) return got;
  if (!record.has_cycle()) {
    return absl::DataLossError(absl::StrCat(path_, ": record ", records_ - 1, " is not a planning cycle"));
  }
  *cycle = std::move(*record.mutable_cycle());
  if (cycle->plan_prediction_is_predict_response()) {
    *cycle->mutable_plan_request()->mutable_predicted_surface() = cycle->predict_response().predicted_surface();
    cycle->clear_plan_prediction_is_predict_response();
  }
  return true;
}

const v1::VoxelMapSnapshot& RecordedMission::WholeMap(std::size_t i) const {
  return whole_maps[i].payload().empty() ? cycles[i].plan_request().map() : whole_maps[i];
}

absl::StatusOr<RecordedMission> ReadRecordedMission(const std::string& path, std::size_t max_cycles) {
  auto reader = RecordedMissionReader::Open(path);
  if (!reader.ok()) return reader.status();
  RecordedMission mission;
  mission.header = (*reader)->header();
  SnapshotChain chain;
  while (max_cycles == 0 || mission.cycles.size() < max_cycles) {
    v1::RecordedPlanningCycle cycle;
    auto more = (*reader)->Next(&cycle);
    if (!more.ok()) {
      mission.truncated = more.status();
      break;
    }
    if (!*more) break;
    // A map sent as a delta, resolved to the whole map it stands for.
    v1::VoxelMapSnapshot whole;
    if (cycle.has_plan_request()) {
      const v1::VoxelMapSnapshot& map = cycle.plan_request().map();
      auto content = chain.Resolve(map, cycle.has_plan_response(), "plan_request.map");
      if (!content.ok()) {
        mission.truncated = absl::DataLossError(absl::StrCat(path, ": cycle ", cycle.cycle(), ": ", content.status().message()));
        break;
      }
      if (map.has_base()) {
        auto encoded = EncodeSnapshot(*content);
        if (!encoded.ok()) return encoded.status();
        whole = *std::move(encoded);
      }
    }
    mission.cycles.push_back(std::move(cycle));
    mission.whole_maps.push_back(std::move(whole));
  }
  if (mission.cycles.empty()) {
    return absl::FailedPreconditionError(absl::StrCat(
        path, " holds no planning cycles", mission.truncated.ok() ? "" : ": " + mission.truncated.ToString()));
  }
  return mission;
}

}  // namespace predrecon
