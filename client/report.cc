// Latency statistics and JSON.
#include "client/report.h"

#include <algorithm>
#include <cmath>
#include <cstdio>

#include "absl/strings/str_cat.h"
#include "absl/strings/str_format.h"

namespace predrecon::client {

// --- Statistics -------------------------------------------------------------

void LatencyStats::Add(const std::string& stage, double ms) {
  auto [it, inserted] = samples_.try_emplace(stage);
  if (inserted) order_.push_back(stage);
  it->second.push_back(ms);
}

double Percentile(std::vector<double> values, double p) {
  if (values.empty()) return 0.0;
  std::sort(values.begin(), values.end());
  const double rank = std::ceil(p / 100.0 * values.size());
  const std::size_t i = static_cast<std::size_t>(std::clamp(rank, 1.0, static_cast<double>(values.size()))) - 1;
  return values[i];
}

LatencyStats::Summary LatencyStats::Summarize(const std::string& stage) const {
  Summary s;
  auto it = samples_.find(stage);
  if (it == samples_.end() || it->second.empty()) return s;
  const std::vector<double>& v = it->second;
  s.count = static_cast<int64_t>(v.size());
  for (double x : v) {
    s.total_ms += x;
    s.max_ms = std::max(s.max_ms, x);
  }
  s.mean_ms = s.total_ms / v.size();
  s.p50_ms = Percentile(v, 50);
  s.p95_ms = Percentile(v, 95);
  return s;
}

// --- JSON -------------------------------------------------------------------

namespace {

std::string Quote(const std::string& s) {
  std::string out = "\"";
  for (unsigned char c : s) {
    switch (c) {
      case '"': out += "\\\""; break;
      case '\\': out += "\\\\"; break;
      case '\n': out += "\\n"; break;
      case '\t': out += "\\t"; break;
      case '\r': out += "\\r"; break;
      default:
        if (c < 0x20) {
          out += absl::StrFormat("\\u%04x", c);
        } else {
          out += static_cast<char>(c);
        }
    }
  }
  return out + "\"";
}

}  // namespace

void JsonWriter::Key(const std::string& key) {
  if (!first_.empty()) {
    if (!first_.back()) out_ += ",";
    first_.back() = false;
    out_ += "\n" + std::string(2 * first_.size(), ' ');
  }
  if (!key.empty()) out_ += Quote(key) + ": ";
}

JsonWriter& JsonWriter::BeginObject(const std::string& key) {
  Key(key);
  out_ += "{";
  first_.push_back(true);
  return *this;
}

JsonWriter& JsonWriter::EndObject() {
  const bool empty = first_.back();
  first_.pop_back();
  if (!empty) out_ += "\n" + std::string(2 * first_.size(), ' ');
  out_ += "}";
  return *this;
}

JsonWriter& JsonWriter::BeginArray(const std::string& key) {
  Key(key);
  out_ += "[";
  first_.push_back(true);
  return *this;
}

JsonWriter& JsonWriter::EndArray() {
  EndObject();
  out_.back() = ']';
  return *this;
}

JsonWriter& JsonWriter::Add(const std::string& key, double value) {
  Key(key);
  if (!std::isfinite(value)) {
    out_ += "null";
  } else {
    out_ += absl::StrFormat("%.6g", value);
  }
  return *this;
}

JsonWriter& JsonWriter::Add(const std::string& key, int64_t value) {
  Key(key);
  out_ += absl::StrCat(value);
  return *this;
}

JsonWriter& JsonWriter::Add(const std::string& key, bool value) {
  Key(key);
  out_ += value ? "true" : "false";
  return *this;
}

JsonWriter& JsonWriter::Add(const std::string& key, const std::string& value) {
  Key(key);
  out_ += Quote(value);
  return *this;
}

// --- Pictures ---------------------------------------------------------------

}  // namespace predrecon::client
