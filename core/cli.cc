#include "core/cli.h"

#include <cstdlib>
#include <iostream>
#include <string>

#include "absl/flags/internal/parse.h"
#include "absl/flags/internal/usage.h"
#include "absl/flags/parse.h"
#include "absl/flags/usage.h"
#include "absl/flags/usage_config.h"
#include "absl/strings/match.h"
#include "absl/strings/str_cat.h"

#ifndef PREDRECON_VERSION
#define PREDRECON_VERSION "unknown"
#endif
#ifndef PREDRECON_GIT_REV
#define PREDRECON_GIT_REV "unknown"
#endif

namespace predrecon {

std::string VersionString() { return absl::StrCat(PREDRECON_VERSION, " (git ", PREDRECON_GIT_REV, ")"); }

std::vector<char*> ParseCommandLine(int argc, char** argv, const char* usage, const char* main_file) {
  absl::SetProgramUsageMessage(usage);
  absl::FlagsUsageConfig config;
  // Abseil records a flag's file without the leading '/' (its default
  // normalize_filename), so an absolute __FILE__ would match nothing.
  std::string suffix = main_file;
  suffix.erase(0, suffix.find_first_not_of('/'));
  config.contains_help_flags = [suffix](absl::string_view file) { return absl::EndsWith(file, suffix); };
  config.contains_helpshort_flags = config.contains_help_flags;
  std::string program = argc > 0 ? argv[0] : "predrecon";
  if (const auto slash = program.rfind('/'); slash != std::string::npos) program.erase(0, slash + 1);
  config.version_string = [program]() { return absl::StrCat(program, " ", VersionString(), "\n"); };
  absl::SetFlagsUsageConfig(config);
  // Abseil's own handling (absl::ParseCommandLine) exits 1 after --help.
  // Parse without it (a bad flag still exits 1 with a message on stderr),
  // then print what was asked for and exit 0: asking for help is no error.
  std::vector<char*> positional = absl::flags_internal::ParseCommandLineImpl(
      argc, argv, absl::flags_internal::ArgvListAction::kRemoveParsedArgs,
      absl::flags_internal::UsageFlagsAction::kIgnoreUsage,
      absl::flags_internal::OnUndefinedFlag::kAbortIfUndefined);
  const int usage_exit = absl::flags_internal::HandleUsageFlags(std::cout, absl::ProgramUsageMessage());
  if (usage_exit != -1) {
    std::cout.flush();
    std::exit(0);
  }
  return positional;
}

}  // namespace predrecon
