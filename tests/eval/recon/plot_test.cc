#include "eval/recon/plot.h"

#include <filesystem>

#include <gtest/gtest.h>
#include <opencv2/imgcodecs.hpp>

namespace predrecon::recon {
namespace {

TEST(PlotTest, DrawsSeriesInTheirColours) {
  PlotPanel panel;
  panel.title = "coverage";
  PlotSeries red{"ours", {255, 0, 0}, {0, 100, 200}, {0, 50, 90}, false};
  PlotSeries blue{"exploration", {0, 0, 255}, {0, 300}, {0, 80}, true};
  panel.series = {red, blue};
  PlotOptions options;
  options.y_max = 100;
  const std::string path = ::testing::TempDir() + "/plot_test.png";
  ASSERT_TRUE(WriteLinePlot(path, {panel, panel}, options).ok());
  const cv::Mat image = cv::imread(path);
  ASSERT_FALSE(image.empty());
  EXPECT_EQ(image.cols, 2 * options.panel_width_px);
  int red_px = 0, blue_px = 0;
  for (int y = 0; y < image.rows; ++y)
    for (int x = 0; x < image.cols; ++x) {
      const cv::Vec3b c = image.at<cv::Vec3b>(y, x);
      red_px += c[2] > 200 && c[1] < 60 && c[0] < 60;
      blue_px += c[0] > 200 && c[1] < 60 && c[2] < 60;
    }
  EXPECT_GT(red_px, 500);
  EXPECT_GT(blue_px, 200);
}

TEST(PlotTest, RejectsBadInput) {
  const std::string path = ::testing::TempDir() + "/plot_bad.png";
  EXPECT_FALSE(WriteLinePlot(path, {}, PlotOptions()).ok());
  PlotPanel panel;
  panel.series.push_back({"x", {0, 0, 0}, {0, 1}, {0}, false});
  EXPECT_EQ(WriteLinePlot(path, {panel}, PlotOptions()).code(), absl::StatusCode::kInvalidArgument);
}

}  // namespace
}  // namespace predrecon::recon
