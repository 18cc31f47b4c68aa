#include "eval/recon/plot.h"

#include <algorithm>
#include <cmath>
#include <map>

#include <opencv2/imgcodecs.hpp>
#include <opencv2/imgproc.hpp>

#include "absl/strings/str_cat.h"
#include "absl/strings/str_format.h"

namespace predrecon::recon {
namespace {

cv::Scalar Bgr(const std::array<int, 3>& rgb) { return cv::Scalar(rgb[2], rgb[1], rgb[0]); }

// A "nice" tick step for a range (1, 2 or 5 times a power of ten).
double TickStep(double range, int ticks) {
  const double raw = range / std::max(1, ticks);
  const double p = std::pow(10.0, std::floor(std::log10(raw)));
  for (double m : {1.0, 2.0, 5.0, 10.0})
    if (raw <= m * p) return m * p;
  return 10 * p;
}

}  // namespace

absl::Status WriteLinePlot(const std::string& path, const std::vector<PlotPanel>& panels, const PlotOptions& o) {
  if (panels.empty()) return absl::InvalidArgumentError("WriteLinePlot: no panels");
  double x_max = o.x_max;
  for (const PlotPanel& panel : panels)
    for (const PlotSeries& s : panel.series) {
      if (s.x.size() != s.y.size()) return absl::InvalidArgumentError(absl::StrCat("series ", s.label, ": x and y differ in length"));
      for (double x : s.x) x_max = o.x_max > 0 ? x_max : std::max(x_max, x);
    }
  if (!(x_max > 0)) x_max = 1.0;
  if (!(o.y_max > o.y_min)) return absl::InvalidArgumentError("WriteLinePlot: y_max must exceed y_min");

  const int legend_h = 60;
  const int W = o.panel_width_px, H = o.panel_height_px;
  cv::Mat image(H + legend_h, W * static_cast<int>(panels.size()), CV_8UC3, cv::Scalar(255, 255, 255));
  const int left = 70, right = 20, top = 56, bottom = 55;
  const double font = 0.5;
  for (std::size_t k = 0; k < panels.size(); ++k) {
    const int x0 = static_cast<int>(k) * W + left, x1 = static_cast<int>(k + 1) * W - right;
    const int y0 = top, y1 = H - bottom;
    auto px = [&](double x, double y) {
      const double u = std::clamp(x / x_max, 0.0, 1.0);
      const double v = std::clamp((y - o.y_min) / (o.y_max - o.y_min), 0.0, 1.0);
      return cv::Point(static_cast<int>(std::lround(x0 + u * (x1 - x0))), static_cast<int>(std::lround(y1 - v * (y1 - y0))));
    };
    // Grid and ticks.
    const double xs = TickStep(x_max, 6), ys = TickStep(o.y_max - o.y_min, 5);
    for (double x = 0; x <= x_max + 1e-9; x += xs) {
      cv::line(image, px(x, o.y_min), px(x, o.y_max), cv::Scalar(225, 225, 225), 1);
      const std::string t = absl::StrFormat("%g", x);
      cv::putText(image, t, px(x, o.y_min) + cv::Point(-4 * static_cast<int>(t.size()), 18), cv::FONT_HERSHEY_SIMPLEX,
                  font, cv::Scalar(60, 60, 60), 1, cv::LINE_AA);
    }
    for (double y = o.y_min; y <= o.y_max + 1e-9; y += ys) {
      cv::line(image, px(0, y), px(x_max, y), cv::Scalar(225, 225, 225), 1);
      cv::putText(image, absl::StrFormat("%g", y), px(0, y) + cv::Point(-45, 5), cv::FONT_HERSHEY_SIMPLEX, font,
                  cv::Scalar(60, 60, 60), 1, cv::LINE_AA);
    }
    cv::rectangle(image, cv::Point(x0, y0), cv::Point(x1, y1), cv::Scalar(80, 80, 80), 1);
    cv::putText(image, panels[k].title, cv::Point(x0, 24), cv::FONT_HERSHEY_SIMPLEX, 0.65, cv::Scalar(0, 0, 0), 1,
                cv::LINE_AA);
    cv::putText(image, o.x_label, cv::Point((x0 + x1) / 2 - 40, H - 12), cv::FONT_HERSHEY_SIMPLEX, font,
                cv::Scalar(0, 0, 0), 1, cv::LINE_AA);
    cv::putText(image, o.y_label, cv::Point(static_cast<int>(k) * W + 6, y0 - 10), cv::FONT_HERSHEY_SIMPLEX, 0.45,
                cv::Scalar(0, 0, 0), 1, cv::LINE_AA);
    for (const PlotSeries& s : panels[k].series) {
      for (std::size_t i = 1; i < s.x.size(); ++i) {
        if (s.dashed && (i / 3) % 2 == 1) continue;
        cv::line(image, px(s.x[i - 1], s.y[i - 1]), px(s.x[i], s.y[i]), Bgr(s.rgb), 2, cv::LINE_AA);
      }
    }
  }
  // Legend: one entry per label, in order of first appearance.
  std::vector<std::pair<std::string, const PlotSeries*>> entries;
  for (const PlotPanel& panel : panels)
    for (const PlotSeries& s : panel.series)
      if (std::none_of(entries.begin(), entries.end(), [&](const auto& e) { return e.first == s.label; }))
        entries.push_back({s.label, &s});
  int x = 20, y = H + 25;
  for (const auto& [label, s] : entries) {
    const int w = 40 + 9 * static_cast<int>(label.size());
    if (x + w > image.cols - 10) x = 20, y += 24;
    cv::line(image, cv::Point(x, y - 5), cv::Point(x + 28, y - 5), Bgr(s->rgb), 3, cv::LINE_AA);
    cv::putText(image, label, cv::Point(x + 34, y), cv::FONT_HERSHEY_SIMPLEX, font, cv::Scalar(0, 0, 0), 1, cv::LINE_AA);
    x += w;
  }
  if (!cv::imwrite(path, image)) return absl::UnavailableError(absl::StrCat("cannot write ", path));
  return absl::OkStatus();
}

}  // namespace predrecon::recon
