// Nearest neighbours on pcl::KdTreeFLANN, and a small parallel-for.
#include "eval/recon/internal/nearest.h"

#include <algorithm>
#include <thread>

#include <pcl/kdtree/kdtree_flann.h>
#include <pcl/point_cloud.h>
#include <pcl/point_types.h>

namespace predrecon::recon::internal {

struct NearestNeighbours::Impl {
  pcl::KdTreeFLANN<pcl::PointXYZ> tree;
};

NearestNeighbours::NearestNeighbours(const std::vector<Eigen::Vector3f>& points_m)
    : impl_(std::make_unique<Impl>()), size_(points_m.size()) {
  if (points_m.empty()) return;
  pcl::PointCloud<pcl::PointXYZ>::Ptr cloud(new pcl::PointCloud<pcl::PointXYZ>);
  cloud->resize(points_m.size());
  for (std::size_t i = 0; i < points_m.size(); ++i) {
    (*cloud)[i].x = points_m[i].x();
    (*cloud)[i].y = points_m[i].y();
    (*cloud)[i].z = points_m[i].z();
  }
  impl_->tree.setSortedResults(true);
  impl_->tree.setInputCloud(cloud);
}

NearestNeighbours::~NearestNeighbours() = default;

bool NearestNeighbours::Nearest(const Eigen::Vector3f& query, int* index, float* squared_distance_m2) const {
  if (size_ == 0) return false;
  pcl::PointXYZ q(query.x(), query.y(), query.z());
  std::vector<int> k_indices(1);
  std::vector<float> k_d2(1);
  if (impl_->tree.nearestKSearch(q, 1, k_indices, k_d2) < 1) return false;
  *index = k_indices[0];
  *squared_distance_m2 = k_d2[0];
  return true;
}

void NearestNeighbours::KNearest(const Eigen::Vector3f& query, int k, std::vector<int>* indices,
                                 std::vector<float>* squared_distances_m2) const {
  indices->clear();
  squared_distances_m2->clear();
  if (size_ == 0 || k <= 0) return;
  pcl::PointXYZ q(query.x(), query.y(), query.z());
  impl_->tree.nearestKSearch(q, std::min<int>(k, static_cast<int>(size_)), *indices, *squared_distances_m2);
}

void ParallelFor(std::size_t n, int threads, const std::function<void(std::size_t, std::size_t)>& body) {
  if (threads <= 0) threads = std::max(1u, std::thread::hardware_concurrency());
  const std::size_t chunks = std::max<std::size_t>(1, std::min<std::size_t>(threads, n / 256 + 1));
  if (chunks == 1) {
    body(0, n);
    return;
  }
  std::vector<std::thread> pool;
  const std::size_t step = (n + chunks - 1) / chunks;
  for (std::size_t c = 1; c < chunks; ++c) {
    const std::size_t b = std::min(n, c * step), e = std::min(n, (c + 1) * step);
    pool.emplace_back([&body, b, e] { body(b, e); });
  }
  body(0, std::min(n, step));
  for (std::thread& t : pool) t.join();
}

}  // namespace predrecon::recon::internal
