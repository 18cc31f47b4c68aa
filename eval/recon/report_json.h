// JSON objects on disk as google.protobuf.Struct: reading a mission's
// report.json or a metrics.json, and merging one object into another file
// (predrecon-eval-recon --report puts its scores into the mission report).
// Numbers come back as doubles; key order is not kept.
//
// Thread-safety: free functions; concurrent writers of one file race.
#pragma once

#include <string>

#include <google/protobuf/struct.pb.h>

#include "absl/status/status.h"
#include "absl/status/statusor.h"

namespace predrecon::recon {

// NOT_FOUND when the file cannot be read; INVALID_ARGUMENT, naming the file,
// when it is not one JSON object.
absl::StatusOr<google::protobuf::Struct> ReadJsonObject(const std::string& path);

// Writes `object` indented; the file is replaced atomically (written beside
// it, then renamed). UNAVAILABLE when it cannot be written.
absl::Status WriteJsonObject(const std::string& path, const google::protobuf::Struct& object);

// Sets `key` of the object in `path` to `value` (replacing an earlier one)
// and writes the file back.
absl::Status MergeIntoJsonFile(const std::string& path, const std::string& key, const google::protobuf::Struct& value);

// The number at a dotted path ("reconstruction.f_score"), or `fallback` when
// a part is missing or not a number.
double NumberAt(const google::protobuf::Struct& object, const std::string& dotted, double fallback);
// The string at a dotted path, or `fallback`.
std::string StringAt(const google::protobuf::Struct& object, const std::string& dotted, const std::string& fallback);

}  // namespace predrecon::recon
