#include "core/point_cloud_io.h"

#include <pcl/io/pcd_io.h>
#include <pcl/io/ply_io.h>
#include <pcl/point_types.h>

#include <algorithm>
#include <filesystem>
#include <numeric>
#include <random>

#include "absl/strings/match.h"
#include "absl/strings/str_cat.h"

namespace predrecon {
namespace {

pcl::PointCloud<pcl::PointNormal> ToPcl(const PointCloud3f& cloud) {
  pcl::PointCloud<pcl::PointNormal> out;
  out.resize(cloud.size());
  for (std::size_t i = 0; i < cloud.size(); ++i) {
    out[i].x = cloud.points_m[i].x();
    out[i].y = cloud.points_m[i].y();
    out[i].z = cloud.points_m[i].z();
    const Eigen::Vector3f n = cloud.has_normals() ? cloud.normals[i] : Eigen::Vector3f::Zero();
    out[i].normal_x = n.x();
    out[i].normal_y = n.y();
    out[i].normal_z = n.z();
  }
  return out;
}

template <typename Writer>
absl::Status Write(const std::string& path, const PointCloud3f& cloud, Writer write) {
  int rc = 0;
  if (cloud.has_normals()) {
    rc = write(ToPcl(cloud));
  } else {
    pcl::PointCloud<pcl::PointXYZ> xyz;
    xyz.resize(cloud.size());
    for (std::size_t i = 0; i < cloud.size(); ++i) {
      xyz[i].x = cloud.points_m[i].x();
      xyz[i].y = cloud.points_m[i].y();
      xyz[i].z = cloud.points_m[i].z();
    }
    rc = write(xyz);
  }
  if (rc != 0) return absl::InternalError(absl::StrCat("cannot write ", path));
  return absl::OkStatus();
}

}  // namespace

absl::Status WritePly(const std::string& path, const PointCloud3f& cloud) {
  if (cloud.empty()) return absl::InvalidArgumentError(absl::StrCat(path, ": nothing to write (empty cloud)"));
  return Write(path, cloud, [&](const auto& pc) { return pcl::io::savePLYFileBinary(path, pc); });
}

absl::Status WritePcd(const std::string& path, const PointCloud3f& cloud) {
  if (cloud.empty()) return absl::InvalidArgumentError(absl::StrCat(path, ": nothing to write (empty cloud)"));
  return Write(path, cloud, [&](const auto& pc) { return pcl::io::savePCDFileBinary(path, pc); });
}

absl::StatusOr<PointCloud3f> ReadPointCloud(const std::string& path) {
  if (!std::filesystem::exists(path)) return absl::NotFoundError(absl::StrCat(path, ": no such file"));
  pcl::PCLPointCloud2 blob;
  int rc = -1;
  if (absl::EndsWith(path, ".ply")) {
    rc = pcl::io::loadPLYFile(path, blob);
  } else if (absl::EndsWith(path, ".pcd")) {
    rc = pcl::io::loadPCDFile(path, blob);
  } else {
    return absl::InvalidArgumentError(absl::StrCat(path, ": expected a .ply or .pcd file"));
  }
  if (rc < 0) return absl::InvalidArgumentError(absl::StrCat(path, ": not a readable point cloud"));
  bool has_normals = false;
  for (const auto& f : blob.fields) has_normals |= f.name == "normal_x";
  PointCloud3f out;
  if (has_normals) {
    pcl::PointCloud<pcl::PointNormal> pc;
    pcl::fromPCLPointCloud2(blob, pc);
    for (const auto& p : pc) {
      out.points_m.emplace_back(p.x, p.y, p.z);
      out.normals.emplace_back(p.normal_x, p.normal_y, p.normal_z);
    }
  } else {
    pcl::PointCloud<pcl::PointXYZ> pc;
    pcl::fromPCLPointCloud2(blob, pc);
    for (const auto& p : pc) out.points_m.emplace_back(p.x, p.y, p.z);
  }
  return out;
}

PointCloud3f Downsample(const PointCloud3f& cloud, std::size_t n, uint64_t seed) {
  if (cloud.size() <= n) return cloud;
  // Partial Fisher-Yates with our own index mapping (std distributions differ
  // between standard libraries; this stays the same everywhere).
  std::vector<uint32_t> index(cloud.size());
  std::iota(index.begin(), index.end(), 0u);
  std::mt19937_64 rng(seed);
  for (std::size_t i = 0; i < n; ++i) {
    const std::size_t j = i + static_cast<std::size_t>(rng() % (cloud.size() - i));
    std::swap(index[i], index[j]);
  }
  index.resize(n);
  std::sort(index.begin(), index.end());
  PointCloud3f out;
  out.points_m.reserve(n);
  for (uint32_t i : index) out.points_m.push_back(cloud.points_m[i]);
  if (cloud.has_normals()) {
    out.normals.reserve(n);
    for (uint32_t i : index) out.normals.push_back(cloud.normals[i]);
  }
  return out;
}

}  // namespace predrecon
