// The mission report's pieces: latency statistics (p50 / p95 per stage), a
// small ordered JSON writer for report.json, and the pictures (the executed
// path drawn over renders of the scene from the top, the side and obliquely;
// the ground-truth coverage coloured on the building).
//
// Frames: world W, metres. Thread-safety: one thread per object.
#pragma once

#include <map>
#include <string>
#include <vector>

#include <Eigen/Core>

#include "absl/status/status.h"
#include "client/coverage.h"
#include "sim/renderer.h"
#include "sim/scene.h"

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

struct PictureOptions {
  int width_px = 1280;
  int height_px = 960;
  double hfov_rad = 70.0 * M_PI / 180.0;
};

// path_top.png, path_side.png, path_oblique.png in `folder`: the scene
// rendered from overview poses that frame the building and the path, the path
// drawn on it (bright where visible, dim where the building hides it; blue at
// the start to red at the end), the capture positions as white dots, the start and
// end marked, and `caption` written in a corner.
absl::Status WritePathPictures(const sim::Renderer& renderer, const sim::Scene& scene,
                               const std::vector<Eigen::Vector3d>& path_m,
                               const std::vector<Eigen::Vector3d>& captures_m, const std::string& caption,
                               const std::string& folder, const PictureOptions& options = {});

// coverage_top.png, coverage_front.png, coverage_back.png in `folder`: the
// building rendered (desaturated) with every visible ground-truth sample
// drawn green when covered and red when not.
absl::Status WriteCoveragePictures(const sim::Renderer& renderer, const sim::Scene& scene,
                                   const CoverageEvaluator& coverage, const std::string& caption,
                                   const std::string& folder, const PictureOptions& options = {});

}  // namespace predrecon::client
