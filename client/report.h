// The mission report's pieces: latency statistics (p50 / p95 per stage) and a
// small ordered JSON writer for report.json. The pictures of a flight over the
// true scene are evaluation (eval/pictures.h).
//
// Frames: world W, metres. Thread-safety: one thread per object.
#pragma once

#include <map>
#include <string>
#include <vector>

#include <Eigen/Core>

#include "absl/status/status.h"

namespace predrecon::client {

// Samples of named durations (milliseconds), summarised as count, mean, p50, p95, max.
class LatencyStats {
 public:
  void Add(const std::string& stage, double ms);
  struct Summary {
    int64_t count = 0;
    double mean_ms = 0, p50_ms = 0, p95_ms = 0, max_ms = 0, total_ms = 0;
  };
  Summary Summarize(const std::string& stage) const;
  // Stages in the order they were first added.
  const std::vector<std::string>& stages() const { return order_; }

 private:
  std::map<std::string, std::vector<double>> samples_;
  std::vector<std::string> order_;
};

// Nearest-rank percentile (p in [0, 100]) of `values`; 0 when empty.
double Percentile(std::vector<double> values, double p);

// Writes JSON with keys in insertion order, two-space indentation.
class JsonWriter {
 public:
  JsonWriter& BeginObject(const std::string& key = "");
  JsonWriter& EndObject();
  JsonWriter& BeginArray(const std::string& key = "");
  JsonWriter& EndArray();
  JsonWriter& Add(const std::string& key, double value);
  JsonWriter& Add(const std::string& key, int64_t value);
  JsonWriter& Add(const std::string& key, int value) { return Add(key, static_cast<int64_t>(value)); }
  JsonWriter& Add(const std::string& key, bool value);
  JsonWriter& Add(const std::string& key, const std::string& value);
  JsonWriter& Add(const std::string& key, const char* value) { return Add(key, std::string(value)); }
  // A value inside an array.
  JsonWriter& Value(double value) { return Add("", value); }
  JsonWriter& Value(const std::string& value) { return Add("", value); }
  std::string str() const { return out_ + "\n"; }

 private:
  void Key(const std::string& key);
  std::string out_;
  std::vector<bool> first_;  // per open container: no element yet
};

}  // namespace predrecon::client
