// TSPLIB ATSP reader (see tsplib.h).
#include "planner_service/tsp/tsplib.h"

#include <cmath>
#include <fstream>
#include <sstream>
#include <vector>

#include "absl/status/status.h"
#include "absl/strings/ascii.h"
#include "absl/strings/numbers.h"
#include "absl/strings/str_cat.h"
#include "absl/strings/str_split.h"

namespace predrecon::planner {
namespace {

absl::Status Bad(absl::string_view source, int line, absl::string_view what) {
  return absl::InvalidArgumentError(absl::StrCat(source, ":", line, ": ", what));
}

absl::StatusOr<std::string> ReadWholeFile(const std::string& path) {
  std::ifstream in(path, std::ios::binary);
  if (!in) return absl::NotFoundError(absl::StrCat("cannot open ", path));
  std::ostringstream text;
  text << in.rdbuf();
  if (in.bad()) return absl::DataLossError(absl::StrCat("cannot read ", path));
  return text.str();
}

}  // namespace

absl::StatusOr<TsplibInstance> ParseTsplibAtsp(absl::string_view text, absl::string_view source) {
  const std::vector<absl::string_view> lines = absl::StrSplit(text, '\n');
  TsplibInstance instance;
  std::string type, weight_type, weight_format;
  int64_t dimension = -1;
  size_t line_index = 0;
  bool in_section = false;
  for (; line_index < lines.size() && !in_section; ++line_index) {
    const int line_no = static_cast<int>(line_index) + 1;
    const absl::string_view line = absl::StripAsciiWhitespace(lines[line_index]);
    if (line.empty()) continue;
    if (line == "EDGE_WEIGHT_SECTION" || line == "EDGE_WEIGHT_SECTION:") {
      in_section = true;
      continue;
    }
    if (line == "EOF") return Bad(source, line_no, "EOF before EDGE_WEIGHT_SECTION");
    const size_t colon = line.find(':');
    if (colon == absl::string_view::npos) {
      return Bad(source, line_no, absl::StrCat("header line is not 'KEY: VALUE': '", line, "'"));
    }
    const absl::string_view key = absl::StripAsciiWhitespace(line.substr(0, colon));
    const std::string value(absl::StripAsciiWhitespace(line.substr(colon + 1)));
    if (key == "NAME") {
      instance.name = value;
    } else if (key == "COMMENT") {
      instance.comment = value;
    } else if (key == "TYPE") {
      type = value;
    } else if (key == "EDGE_WEIGHT_TYPE") {
      weight_type = value;
    } else if (key == "EDGE_WEIGHT_FORMAT") {
      weight_format = value;
    } else if (key == "DIMENSION") {
      if (!absl::SimpleAtoi(value, &dimension) || dimension < 1 || dimension > kMaxTsplibDimension) {
        return Bad(source, line_no,
                   absl::StrCat("DIMENSION must be an integer in [1, ", kMaxTsplibDimension, "], got '", value, "'"));
      }
    }
    // Other keys (DISPLAY_DATA_TYPE, ...) do not matter for an explicit matrix.
  }
  if (!in_section) return absl::InvalidArgumentError(absl::StrCat(source, ": no EDGE_WEIGHT_SECTION"));
  if (type != "ATSP") {
    return absl::InvalidArgumentError(absl::StrCat(source, ": TYPE must be ATSP, got '", type, "'"));
  }
  if (weight_type != "EXPLICIT") {
    return absl::InvalidArgumentError(
        absl::StrCat(source, ": EDGE_WEIGHT_TYPE must be EXPLICIT, got '", weight_type, "'"));
  }
  if (weight_format != "FULL_MATRIX") {
    return absl::InvalidArgumentError(
        absl::StrCat(source, ": EDGE_WEIGHT_FORMAT must be FULL_MATRIX, got '", weight_format, "'"));
  }
  if (dimension < 1) return absl::InvalidArgumentError(absl::StrCat(source, ": no DIMENSION"));

  const int n = static_cast<int>(dimension);
  const int64_t expected = static_cast<int64_t>(n) * n;
  instance.costs.resize(n, n);
  int64_t count = 0;
  bool saw_eof = false;
  for (; line_index < lines.size() && !saw_eof; ++line_index) {
    const int line_no = static_cast<int>(line_index) + 1;
    for (absl::string_view token : absl::StrSplit(lines[line_index], absl::ByAnyChar(" \t\r"), absl::SkipEmpty())) {
      if (token == "EOF") {
        saw_eof = true;
        break;
      }
      double value = 0.0;
      if (!absl::SimpleAtod(token, &value) || !std::isfinite(value)) {
        return Bad(source, line_no, absl::StrCat("edge weight '", token, "' is not a finite number"));
      }
      if (count >= expected) {
        return Bad(source, line_no, absl::StrCat("more than ", expected, " edge weights for DIMENSION ", n));
      }
      instance.costs(count / n, count % n) = value;
      ++count;
    }
  }
  if (count != expected) {
    return absl::InvalidArgumentError(absl::StrCat(source, ": expected ", expected, " edge weights for DIMENSION ",
                                                   n, ", found ", count));
  }
  return instance;
}

absl::StatusOr<TsplibInstance> ReadTsplibAtsp(const std::string& path) {
  absl::StatusOr<std::string> text = ReadWholeFile(path);
  if (!text.ok()) return text.status();
  return ParseTsplibAtsp(*text, path);
}

absl::StatusOr<std::map<std::string, double>> ReadTsplibOptima(const std::string& path) {
  absl::StatusOr<std::string> text = ReadWholeFile(path);
  if (!text.ok()) return text.status();
  std::map<std::string, double> optima;
  int line_no = 0;
  for (absl::string_view line : absl::StrSplit(*text, '\n')) {
    ++line_no;
    line = absl::StripAsciiWhitespace(line);
    if (line.empty() || line[0] == '#') continue;
    const std::vector<absl::string_view> fields = absl::StrSplit(line, absl::ByAnyChar(" \t"), absl::SkipEmpty());
    double value = 0.0;
    if (fields.size() != 2 || !absl::SimpleAtod(fields[1], &value) || !std::isfinite(value)) {
      return Bad(path, line_no, absl::StrCat("expected 'NAME VALUE', got '", line, "'"));
    }
    optima[std::string(fields[0])] = value;
  }
  return optima;
}

}  // namespace predrecon::planner
