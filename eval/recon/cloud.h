// Point-cloud helpers of the reconstruction evaluation: coloured clouds,
// voxel resampling (Tanks and Temples' 0.05 m step), statistical outlier
// removal, binary PLY with colours, and point-splat pictures.
//
// Frame: whatever frame the points are in (the world frame W, metres, for
// everything predrecon-eval-recon makes). Thread-safety: free functions on
// values; the ones that take `threads` use their own std::threads.
#pragma once

#include <array>
#include <cstdint>
#include <string>
#include <vector>

#include <Eigen/Core>

#include "absl/status/status.h"

namespace predrecon::recon {

using Rgb = std::array<uint8_t, 3>;

// Points with one colour each (colors empty or as long as points_m).
struct ColoredCloud {
  std::vector<Eigen::Vector3f> points_m;
  std::vector<Rgb> colors;

  std::size_t size() const { return points_m.size(); }
  bool empty() const { return points_m.empty(); }
};

// The centroid of the points in each occupied cube of side `voxel_m`
// (cubes aligned with the origin), as Open3D's voxel_down_sample, which
// Tanks and Temples uses; colours are averaged too. Deterministic: output
// in the order of the cubes' integer coordinates. Precondition: voxel_m > 0.
ColoredCloud VoxelDownsample(const ColoredCloud& cloud, double voxel_m);
std::vector<Eigen::Vector3f> VoxelDownsample(const std::vector<Eigen::Vector3f>& points_m, double voxel_m);

// Statistical outlier removal (as PCL's StatisticalOutlierRemoval): a point
// is an outlier when its mean distance to its `neighbours` nearest points
// exceeds mean + std_ratio * stddev of that figure over the cloud. Returns
// one flag per point, true to keep. Clouds with at most `neighbours` points
// are kept whole. `threads` <= 0: hardware concurrency.
std::vector<bool> StatisticalInliers(const std::vector<Eigen::Vector3f>& points_m, int neighbours, double std_ratio,
                                     int threads);

// Binary little-endian PLY with float x, y, z and uchar red, green, blue
// (grey when the cloud has no colours). Errors: kInvalidArgument for
// colours of the wrong count, kUnavailable when the file cannot be written.
absl::Status WriteColoredPly(const std::string& path, const ColoredCloud& cloud);

// One picture of point splats: `clouds` drawn side by side as square
// panels of `panel_px` pixels, each seen from the same oblique direction
// (from the south-west, 30 degrees down, orthographic) framing `lo`..`hi`,
// nearer points over farther ones, on a white background. Errors:
// kInvalidArgument for no panels or a bad size, kUnavailable when the file
// cannot be written.
absl::Status WriteSplatPng(const std::string& path, const std::vector<const ColoredCloud*>& clouds,
                           const Eigen::Vector3f& lo, const Eigen::Vector3f& hi, int panel_px = 640);

// Colour for an error e in [0, 1] (0 good: blue, 0.5 yellow-green,
// 1 bad: red); values above 1 are drawn dark red, as outliers.
Rgb ErrorColor(double e);

}  // namespace predrecon::recon
