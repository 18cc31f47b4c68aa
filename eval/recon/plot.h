// Line plots as PNG (OpenCV drawing): coverage against flight time for the
// mission benchmark. Panels side by side, shared legend, axes with ticks.
//
// Thread-safety: a pure function of its inputs.
#pragma once

#include <array>
#include <string>
#include <vector>

#include "absl/status/status.h"

namespace predrecon::recon {

struct PlotSeries {
  std::string label;           // legend text; series with the same label share one entry
  std::array<int, 3> rgb = {0, 0, 0};
  std::vector<double> x, y;    // same length
  bool dashed = false;
};

struct PlotPanel {
  std::string title;
  std::vector<PlotSeries> series;
};

struct PlotOptions {
  std::string x_label = "x";
  std::string y_label = "y";
  double y_min = 0.0, y_max = 1.0;  // fixed y range
  double x_max = 0.0;               // 0: the largest x of all series
  int panel_width_px = 640;
  int panel_height_px = 420;
};

// INVALID_ARGUMENT for no panels or series of unequal length; UNAVAILABLE
// when the file cannot be written.
absl::Status WriteLinePlot(const std::string& path, const std::vector<PlotPanel>& panels, const PlotOptions& options);

}  // namespace predrecon::recon
