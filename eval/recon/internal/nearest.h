// Nearest-neighbour queries on a point set (pcl::KdTreeFLANN behind a
// pimpl, so PCL stays out of the public headers). Private to tools/recon.
//
// Thread-safety: after construction, queries may run from many threads at
// once (FLANN's search is const; PCL's *OMP filters share a tree likewise).
#pragma once

#include <functional>
#include <memory>
#include <vector>

#include <Eigen/Core>

namespace predrecon::recon::internal {

class NearestNeighbours {
 public:
  // Indexes a copy of `points_m`. An empty set answers every query with none.
  explicit NearestNeighbours(const std::vector<Eigen::Vector3f>& points_m);
  ~NearestNeighbours();
  NearestNeighbours(const NearestNeighbours&) = delete;
  NearestNeighbours& operator=(const NearestNeighbours&) = delete;

  // Index of the nearest point and its squared distance; false when empty.
  bool Nearest(const Eigen::Vector3f& query, int* index, float* squared_distance_m2) const;
  // The k nearest points' squared distances, ascending (fewer when the set is
  // smaller); the query point itself counts when it belongs to the set.
  void KNearest(const Eigen::Vector3f& query, int k, std::vector<int>* indices,
                std::vector<float>* squared_distances_m2) const;
  std::size_t size() const { return size_; }

 private:
  struct Impl;
  std::unique_ptr<Impl> impl_;
  std::size_t size_ = 0;
};

// Runs body(begin, end) over [0, n) split in `threads` contiguous chunks
// (threads <= 0: hardware concurrency), on std::threads; the calling
// thread takes the first chunk.
void ParallelFor(std::size_t n, int threads, const std::function<void(std::size_t, std::size_t)>& body);

}  // namespace predrecon::recon::internal
