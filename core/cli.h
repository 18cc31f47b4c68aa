// Command-line set-up shared by the predrecon-* executables: a usage message,
// --help that lists the program's own flags (not every library's), --version,
// parsing.
//
// Conventions (README.md, "Command-line conventions"): --help (and
// --helpfull, --helpshort, --helppackage, --helpmatch=S) print to stdout and
// exit 0; --version prints "<program> <version> (git <rev>)" to stdout and
// exits 0; an unknown flag or a bad flag value is reported on stderr with
// exit status 1. Tools report their own errors on stderr with a non-zero exit.
#pragma once

#include <string>
#include <vector>

namespace predrecon {

// Sets the usage message, makes --help / --helpshort show the flags defined
// in files whose path ends with `main_file` (e.g. "server/main.cc", or
// __FILE__), parses
// the command line (exiting 0 after --help or --version, 1 after a bad flag)
// and returns the positional arguments, argv[0] first.
std::vector<char*> ParseCommandLine(int argc, char** argv, const char* usage, const char* main_file);

// "0.1.0 (git 534d712)": the project version and the commit the build was
// configured at ("unknown" outside a git checkout).
std::string VersionString();

}  // namespace predrecon
