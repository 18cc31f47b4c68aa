// Fuzz target "recorded_mission": the recorded-mission reader
// (core/recorded_mission.h) on an arbitrary file: open (header record), then
// every cycle until the end or the first DATA_LOSS. The reader takes a path,
// so the input is written to a scratch file first.
#include "core/recorded_mission.h"
#include "fuzz/fuzz_support.h"

extern "C" int LLVMFuzzerTestOneInput(const uint8_t* data, size_t size) {
  predrecon::fuzz::QuietProtobuf();
  const std::string path = predrecon::fuzz::WriteScratch("mission.prmission", data, size);
  auto reader = predrecon::RecordedMissionReader::Open(path);
  if (!reader.ok()) return 0;
  predrecon::v1::RecordedPlanningCycle cycle;
  for (int i = 0; i < 100000; ++i) {
    absl::StatusOr<bool> more = (*reader)->Next(&cycle);
    if (!more.ok() || !*more) break;
  }
  return 0;
}
