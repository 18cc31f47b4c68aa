// Child processes for tests that run the predrecon-* executables: spawn with
// stdout and stderr on one pipe, read until a pattern, wait for the exit.
#pragma once

#include <sys/types.h>

#include <chrono>
#include <regex>
#include <string>
#include <vector>

namespace predrecon::testing {

struct Child {
  pid_t pid = -1;
  int out = -1;  // the read end of the child's stdout and stderr
};

// Starts `binary` with `args` (argv[0] is the binary).
Child Spawn(const std::string& binary, const std::vector<std::string>& args);

// Reads from `fd` until `pattern` matches the output so far or the time runs
// out; returns the output read. `match` holds the match (empty if none).
std::string ReadUntil(int fd, const std::regex& pattern, std::chrono::seconds timeout, std::smatch* match);

// Waits for the child to exit; returns its exit code, or -1 on a signal or
// when the time runs out (the child is then killed).
int WaitExit(pid_t pid, std::chrono::seconds timeout);

// Runs `binary` to its end, reading all it writes into `output` (so a
// talkative child never blocks on a full pipe); returns the exit code, or -1
// on a signal or when the time runs out (the child is then killed).
int RunToExit(const std::string& binary, const std::vector<std::string>& args, std::chrono::seconds timeout,
              std::string* output);

// What is left to read on `fd` without blocking.
std::string DrainOutput(int fd);

}  // namespace predrecon::testing
