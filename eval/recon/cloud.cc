// Voxel resampling, outlier removal, coloured PLY and splat pictures.
#include "eval/recon/cloud.h"

#include <algorithm>
#include <cmath>
#include <cstdio>
#include <cstring>
#include <fstream>
#include <numeric>

#include <Eigen/Geometry>
#include <opencv2/imgcodecs.hpp>
#include <opencv2/imgproc.hpp>

#include "absl/container/flat_hash_map.h"
#include "absl/strings/str_cat.h"
#include "eval/recon/internal/nearest.h"

namespace predrecon::recon {
namespace {

// Voxel coordinates packed in 21 bits each (+-2^20 voxels: +-52 km at 0.05 m).
uint64_t VoxelKey(const Eigen::Vector3f& p, double voxel_m) {
  constexpr int64_t kBias = int64_t{1} << 20;
  auto part = [&](float v) {
    const int64_t i = static_cast<int64_t>(std::floor(v / voxel_m)) + kBias;
    return static_cast<uint64_t>(std::clamp<int64_t>(i, 0, (kBias << 1) - 1));
  };
  return (part(p.x()) << 42) | (part(p.y()) << 21) | part(p.z());
}

}  // namespace

ColoredCloud VoxelDownsample(const ColoredCloud& cloud, double voxel_m) {
  struct Sum {
    Eigen::Vector3d p = Eigen::Vector3d::Zero();
    Eigen::Vector3d rgb = Eigen::Vector3d::Zero();
    double n = 0;
  };
  const bool colored = cloud.colors.size() == cloud.points_m.size() && !cloud.empty();
  absl::flat_hash_map<uint64_t, uint32_t> index;
  std::vector<std::pair<uint64_t, Sum>> sums;
  for (std::size_t i = 0; i < cloud.size(); ++i) {
    const uint64_t key = VoxelKey(cloud.points_m[i], voxel_m);
    auto [it, inserted] = index.try_emplace(key, static_cast<uint32_t>(sums.size()));
    if (inserted) sums.emplace_back(key, Sum());
    Sum& s = sums[it->second].second;
    s.p += cloud.points_m[i].cast<double>();
    if (colored) {
      const Rgb& c = cloud.colors[i];
      s.rgb += Eigen::Vector3d(c[0], c[1], c[2]);
    }
    s.n += 1;
  }
  index = {};
  std::sort(sums.begin(), sums.end(), [](const auto& a, const auto& b) { return a.first < b.first; });
  ColoredCloud out;
  out.points_m.reserve(sums.size());
  for (const auto& [key, s] : sums) {
    out.points_m.push_back((s.p / s.n).cast<float>());
    if (colored) {
      const Eigen::Vector3d rgb = s.rgb / s.n;
      out.colors.push_back({static_cast<uint8_t>(std::lround(rgb[0])), static_cast<uint8_t>(std::lround(rgb[1])),
                            static_cast<uint8_t>(std::lround(rgb[2]))});
    }
  }
  return out;
}

std::vector<Eigen::Vector3f> VoxelDownsample(const std::vector<Eigen::Vector3f>& points_m, double voxel_m) {
  ColoredCloud c;
  c.points_m = points_m;
  return VoxelDownsample(c, voxel_m).points_m;
}

std::vector<bool> StatisticalInliers(const std::vector<Eigen::Vector3f>& points_m, int neighbours, double std_ratio,
                                     int threads) {
  std::vector<bool> keep(points_m.size(), true);
  if (neighbours <= 0 || points_m.size() <= static_cast<std::size_t>(neighbours)) return keep;
  internal::NearestNeighbours tree(points_m);
  std::vector<double> mean_distance(points_m.size(), 0.0);
  internal::ParallelFor(points_m.size(), threads, [&](std::size_t begin, std::size_t end) {
    std::vector<int> idx;
    std::vector<float> d2;
    for (std::size_t i = begin; i < end; ++i) {
      tree.KNearest(points_m[i], neighbours + 1, &idx, &d2);  // the first is the point itself
      double sum = 0;
      for (std::size_t k = 1; k < d2.size(); ++k) sum += std::sqrt(static_cast<double>(d2[k]));
      mean_distance[i] = d2.size() > 1 ? sum / static_cast<double>(d2.size() - 1) : 0.0;
    }
  });
  double mean = 0, sq = 0;
  for (double d : mean_distance) mean += d;
  mean /= static_cast<double>(mean_distance.size());
  for (double d : mean_distance) sq += (d - mean) * (d - mean);
  const double stddev = std::sqrt(sq / std::max<double>(1.0, static_cast<double>(mean_distance.size() - 1)));
  const double limit = mean + std_ratio * stddev;
  for (std::size_t i = 0; i < points_m.size(); ++i) keep[i] = mean_distance[i] <= limit;
  return keep;
}

absl::Status WriteColoredPly(const std::string& path, const ColoredCloud& cloud) {
  if (!cloud.colors.empty() && cloud.colors.size() != cloud.points_m.size()) {
    return absl::InvalidArgumentError(
        absl::StrCat("WriteColoredPly: ", cloud.colors.size(), " colours for ", cloud.points_m.size(), " points"));
  }
  std::ofstream out(path, std::ios::binary);
  if (!out) return absl::UnavailableError(absl::StrCat("cannot write ", path));
  out << "ply\nformat binary_little_endian 1.0\ncomment predrecon-eval-recon\nelement vertex " << cloud.size()
      << "\nproperty float x\nproperty float y\nproperty float z\n"
      << "property uchar red\nproperty uchar green\nproperty uchar blue\nend_header\n";
  std::vector<char> buffer(cloud.size() * 15);
  for (std::size_t i = 0; i < cloud.size(); ++i) {
    char* b = &buffer[i * 15];
    std::memcpy(b, cloud.points_m[i].data(), 12);  // x86-64 and ARM64 are little-endian
    const Rgb c = cloud.colors.empty() ? Rgb{160, 160, 160} : cloud.colors[i];
    std::memcpy(b + 12, c.data(), 3);
  }
  out.write(buffer.data(), static_cast<std::streamsize>(buffer.size()));
  if (!out) return absl::UnavailableError(absl::StrCat("cannot write ", path));
  return absl::OkStatus();
}

absl::Status WriteSplatPng(const std::string& path, const std::vector<const ColoredCloud*>& clouds,
                           const Eigen::Vector3f& lo, const Eigen::Vector3f& hi, int panel_px) {
  if (clouds.empty() || panel_px < 16 || panel_px > 8192) {
    return absl::InvalidArgumentError("WriteSplatPng: no panels or a panel size outside [16, 8192]");
  }
  const int size = panel_px;
  cv::Mat image(size, size * static_cast<int>(clouds.size()), CV_8UC3, cv::Scalar(255, 255, 255));
  const double az = -0.75 * M_PI, el = 30.0 * M_PI / 180.0;
  const Eigen::Vector3d view(std::cos(el) * std::cos(az), std::cos(el) * std::sin(az), -std::sin(el));
  const Eigen::Vector3d right = Eigen::Vector3d::UnitZ().cross(-view).normalized();
  const Eigen::Vector3d up = (-view).cross(right).normalized();
  const Eigen::Vector3d centre = 0.5 * (lo + hi).cast<double>();
  const double extent = std::max(1e-3, 0.55 * (hi - lo).cast<double>().norm());
  const int splat = std::max(1, size / 400);
  for (std::size_t panel = 0; panel < clouds.size(); ++panel) {
    const ColoredCloud& cloud = *clouds[panel];
    std::vector<float> depth(static_cast<std::size_t>(size) * size, 1e30f);
    for (std::size_t i = 0; i < cloud.size(); ++i) {
      const Eigen::Vector3d p = cloud.points_m[i].cast<double>() - centre;
      const int u = static_cast<int>((0.5 + p.dot(right) / (2 * extent)) * size);
      const int v = static_cast<int>((0.5 - p.dot(up) / (2 * extent)) * size);
      const float z = static_cast<float>(p.dot(view));
      const Rgb c = cloud.colors.empty() ? Rgb{120, 120, 120} : cloud.colors[i];
      for (int dv = 0; dv <= splat; ++dv) {
        for (int du = 0; du <= splat; ++du) {
          const int x = u + du, y = v + dv;
          if (x < 0 || y < 0 || x >= size || y >= size) continue;
          float& d = depth[static_cast<std::size_t>(y) * size + x];
          if (z >= d) continue;
          d = z;
          cv::Vec3b& px = image.at<cv::Vec3b>(y, static_cast<int>(panel) * size + x);
          px = cv::Vec3b(c[2], c[1], c[0]);  // OpenCV is BGR
        }
      }
    }
  }
  std::vector<int> params = {cv::IMWRITE_PNG_COMPRESSION, 3};
  bool ok = false;
  try {
    ok = cv::imwrite(path, image, params);
  } catch (const cv::Exception&) {
    ok = false;
  }
  if (!ok) return absl::UnavailableError(absl::StrCat("cannot write ", path));
  return absl::OkStatus();
}

Rgb ErrorColor(double e) {
  if (!(e <= 1.0)) return {110, 0, 20};
  static const double anchors[5][3] = {{40, 60, 200}, {30, 160, 200}, {150, 210, 60}, {250, 190, 30}, {230, 30, 30}};
  const double t = std::clamp(e, 0.0, 1.0) * 4.0;
  const int i = std::min(3, static_cast<int>(t));
  const double f = t - i;
  Rgb c;
  for (int k = 0; k < 3; ++k) c[k] = static_cast<uint8_t>(anchors[i][k] * (1 - f) + anchors[i + 1][k] * f);
  return c;
}

}  // namespace predrecon::recon
