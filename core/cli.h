// Command-line set-up shared by the predrecon-* executables: a usage message,
// --help that lists the program's own flags (not every library's), parsing.
#pragma once

#include <vector>

namespace predrecon {

// Sets the usage message, makes --help / --helpshort show the flags defined
// in files whose path ends with `main_file` (e.g. "server/main.cc"), parses
// the command line (exiting on --help or a bad flag, as Abseil does) and
// returns the positional arguments, argv[0] first.
std::vector<char*> ParseCommandLine(int argc, char** argv, const char* usage, const char* main_file);

}  // namespace predrecon
