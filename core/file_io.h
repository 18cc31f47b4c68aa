// Files written so that a crash or a full disk never leaves half of one.
#pragma once

#include <cstddef>
#include <string>

#include "absl/status/status.h"

namespace predrecon {

// Writes `size` bytes to a hidden temporary beside `path` and renames it over
// `path` once complete: a crash or a full disk leaves the old file or none,
// never a truncated one. kUnavailable naming the path and the reason.
absl::Status WriteFileAtomically(const std::string& path, const void* data, std::size_t size);

}  // namespace predrecon
