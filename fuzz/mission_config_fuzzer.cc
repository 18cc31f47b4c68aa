// Fuzz target "mission_config": the MissionConfig textproto loader
// (core/mission_config.h: protobuf text format over the defaults, then
// ValidateMissionConfig) on arbitrary text. What it accepts must survive a
// text-format round trip (checked).
#include <cstdio>
#include <cstdlib>
#include <string>

#include "core/mission_config.h"
#include "core/validation.h"
#include "fuzz/fuzz_support.h"
#include "google/protobuf/text_format.h"
#include "google/protobuf/util/message_differencer.h"

extern "C" int LLVMFuzzerTestOneInput(const uint8_t* data, size_t size) {
  const std::string text(reinterpret_cast<const char*>(data), size);
  static const predrecon::v1::MissionConfig base = predrecon::DefaultMissionConfig();
  absl::StatusOr<predrecon::v1::MissionConfig> config = predrecon::ParseMissionConfig(text, base);
  if (!config.ok()) return 0;
  std::string again;
  google::protobuf::TextFormat::PrintToString(*config, &again);
  absl::StatusOr<predrecon::v1::MissionConfig> round = predrecon::ParseMissionConfig(again, base);
  if (!round.ok() || !google::protobuf::util::MessageDifferencer::Equals(*config, *round)) {
    std::fprintf(stderr, "mission config does not round-trip: %s\n",
                 round.ok() ? "differs" : round.status().ToString().c_str());
    std::abort();
  }
  return 0;
}
