// Reading and writing recorded-mission files (format: proto/predrecon/v1/
// mission.proto and docs/api.md): a header record, then one record per
// planning cycle, each length-delimited.
//
// Thread-safety: a writer or reader is used by one thread at a time.
#pragma once

#include <cstdint>
#include <fstream>
#include <memory>
#include <string>
#include <vector>

#include "absl/status/status.h"
#include "absl/status/statusor.h"
#include "predrecon/v1/mission.pb.h"

namespace google::protobuf::io {
class IstreamInputStream;
}  // namespace google::protobuf::io

namespace predrecon {

class RecordedMissionWriter {
 public:
  // Creates (truncates) `path` and writes the header.
  static absl::StatusOr<std::unique_ptr<RecordedMissionWriter>> Create(const std::string& path,
                                                                        const v1::RecordedMissionHeader& header);
  // Goes on with the recording an interrupted writer left at `path`: its
  // header and every whole cycle before the first torn or corrupt record are
  // kept (returned in `header` and `kept`), written to a temporary beside it
  // and renamed over it, and the writer appends from there. Errors: those of
  // RecordedMissionReader::Open; NOT_FOUND / DATA_LOSS when writing fails.
  static absl::StatusOr<std::unique_ptr<RecordedMissionWriter>> Resume(const std::string& path,
                                                                        v1::RecordedMissionHeader* header,
                                                                        std::vector<v1::RecordedPlanningCycle>* kept);
  // Appends one cycle; flushed to the OS so a crash loses at most this
  // record. A plan request's prediction equal to the predict response's is
  // written once (RecordedPlanningCycle.plan_prediction_is_predict_response;
  // the reader puts it back).
  absl::Status Append(const v1::RecordedPlanningCycle& cycle);
  absl::Status Close();
  ~RecordedMissionWriter();

  uint64_t cycles_written() const { return cycles_; }

 private:
  explicit RecordedMissionWriter(std::string path) : path_(std::move(path)) {}
  absl::Status Write(const v1::MissionRecord& record);

  std::string path_;
  std::ofstream out_;
  uint64_t cycles_ = 0;
};

class RecordedMissionReader {
 public:
  // Opens `path` and reads the header. NOT_FOUND when the file cannot be
  // opened; DATA_LOSS when it does not start with a valid header record.
  static absl::StatusOr<std::unique_ptr<RecordedMissionReader>> Open(const std::string& path);
  ~RecordedMissionReader();

  const v1::RecordedMissionHeader& header() const { return header_; }

  // Reads the next cycle into `cycle`. Returns true on a record, false at the
  // clean end of the file; DATA_LOSS on a truncated or corrupt record (the
  // cycles read before it stay valid).
  absl::StatusOr<bool> Next(v1::RecordedPlanningCycle* cycle);

 private:
  RecordedMissionReader() = default;
  absl::StatusOr<bool> ReadRecord(v1::MissionRecord* record);

  std::string path_;
  std::ifstream in_;
  std::unique_ptr<google::protobuf::io::IstreamInputStream> stream_;
  v1::RecordedMissionHeader header_;
  uint64_t records_ = 0;
};

// A whole recorded mission in memory: what predrecon-replan and
// predrecon-loadtest replay.
struct RecordedMission {
  v1::RecordedMissionHeader header;
  std::vector<v1::RecordedPlanningCycle> cycles;
  // OK, or the DATA_LOSS of a truncated or corrupt record after `cycles`
  // (those read before it are kept), or of a map delta on no earlier map.
  absl::Status truncated;
  // Per cycle, where its plan request's map is a delta (VoxelMapSnapshot.
  // base), the whole map it stands for, encoded; else empty.
  std::vector<v1::VoxelMapSnapshot> whole_maps;
  // Cycle i's map as a whole snapshot: the recorded one, or the delta resolved.
  const v1::VoxelMapSnapshot& WholeMap(std::size_t i) const;
};

// Reads `path` whole, at most `max_cycles` cycles (0: all), resolving map
// deltas (whole_maps). Errors: those of
// RecordedMissionReader::Open; FAILED_PRECONDITION when the file holds no
// planning cycle (not even before a corrupt record).
absl::StatusOr<RecordedMission> ReadRecordedMission(const std::string& path, std::size_t max_cycles = 0);

}  // namespace predrecon
