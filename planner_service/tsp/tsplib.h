// Reader for TSPLIB asymmetric TSP files (TYPE: ATSP, EDGE_WEIGHT_TYPE:
// EXPLICIT, EDGE_WEIGHT_FORMAT: FULL_MATRIX), the benchmark instances of the
// ATSP solver, and for the OPTIMA.txt list of their optimal tour lengths
// kept beside them in shared/data/tsplib. Thread-safe (no shared state).
#pragma once

#include <map>
#include <string>

#include "Eigen/Core"
#include "absl/status/statusor.h"
#include "absl/strings/string_view.h"

namespace predrecon::planner {

struct TsplibInstance {
  std::string name;     // NAME, or empty
  std::string comment;  // COMMENT, or empty
  // DIMENSION x DIMENSION, row = from, column = to, as in the file (TSPLIB's
  // diagonal holds a large "forbidden" value; the ATSP solver ignores it).
  Eigen::MatrixXd costs;
};

// The largest DIMENSION accepted (a dense matrix of it is ~200 MB).
inline constexpr int kMaxTsplibDimension = 5000;

// Parses the text of a TSPLIB ATSP file. Errors: INVALID_ARGUMENT for a bad
// or unsupported header (another TYPE, EDGE_WEIGHT_TYPE or FORMAT, a missing
// or bad DIMENSION, no EDGE_WEIGHT_SECTION), a non-numeric weight, or a wrong
// number of weights; the message names `source` and, where it can, the line.
absl::StatusOr<TsplibInstance> ParseTsplibAtsp(absl::string_view text, absl::string_view source = "<text>");

// Reads and parses `path`. Errors: NOT_FOUND when the file cannot be opened,
// otherwise as ParseTsplibAtsp.
absl::StatusOr<TsplibInstance> ReadTsplibAtsp(const std::string& path);

// Reads an optima list: lines "NAME VALUE", '#' comments and blank lines
// ignored. Errors: NOT_FOUND (cannot open), INVALID_ARGUMENT (a bad line).
absl::StatusOr<std::map<std::string, double>> ReadTsplibOptima(const std::string& path);

}  // namespace predrecon::planner
