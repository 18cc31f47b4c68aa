#include "core/cli.h"

#include <string>

#include "absl/flags/parse.h"
#include "absl/flags/usage.h"
#include "absl/flags/usage_config.h"
#include "absl/strings/match.h"

namespace predrecon {

std::vector<char*> ParseCommandLine(int argc, char** argv, const char* usage, const char* main_file) {
  absl::SetProgramUsageMessage(usage);
  absl::FlagsUsageConfig config;
  const std::string suffix = main_file;
  config.contains_help_flags = [suffix](absl::string_view file) { return absl::EndsWith(file, suffix); };
  config.contains_helpshort_flags = config.contains_help_flags;
  absl::SetFlagsUsageConfig(config);
  return absl::ParseCommandLine(argc, argv);
}

}  // namespace predrecon
