// The ATSP solver's working copy of a cost matrix: dense, row-major (row =
// from, column = to), with the open-path form folded in (returning to node 0
// costs nothing, so an open path from 0 is a closed tour on this matrix).
// Private to planner_service/tsp.
#pragma once

#include <vector>

#include "Eigen/Core"

namespace predrecon::planner::internal {

class CostMatrix {
 public:
  // `costs` must be square and already validated. With `open_path`, column 0
  // becomes 0 (the cost of closing the tour back to the start). The diagonal
  // becomes 0 and is never read by the solver.
  CostMatrix(const Eigen::MatrixXd& costs, bool open_path) : n_(static_cast<int>(costs.rows())) {
    data_.resize(static_cast<size_t>(n_) * n_);
    for (int i = 0; i < n_; ++i) {
      for (int j = 0; j < n_; ++j) {
        double v = (i == j || (open_path && j == 0)) ? 0.0 : costs(i, j);
        data_[static_cast<size_t>(i) * n_ + j] = v;
      }
    }
  }

  int size() const { return n_; }
  double operator()(int from, int to) const { return data_[static_cast<size_t>(from) * n_ + to]; }

  // Cost of the closed tour `tour` (a permutation of 0..n-1).
  double TourCost(const std::vector<int>& tour) const {
    double sum = 0.0;
    const int m = static_cast<int>(tour.size());
    for (int i = 0; i < m; ++i) sum += (*this)(tour[i], tour[i + 1 == m ? 0 : i + 1]);
    return sum;
  }

 private:
  int n_;
  std::vector<double> data_;
};

}  // namespace predrecon::planner::internal
