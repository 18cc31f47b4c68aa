#include "spm_service/completion_metrics.h"

#include <algorithm>
#include <cmath>
#include <cstdint>

#include "core/point_grid.h"

namespace predrecon::spm {
namespace {

// The `quantile` of the points' largest per-axis offsets from `centre` (1: the
// largest half-extent; below 1, a few stray points do not set it).
double HalfExtent(const std::vector<Eigen::Vector3f>& points, const Eigen::Vector3f& centre, double quantile) {
  if (points.empty()) return 0.0;
  std::vector<float> offsets;
  offsets.reserve(points.size());
  for (const Eigen::Vector3f& p : points) offsets.push_back((p - centre).cwiseAbs().maxCoeff());
  const size_t k = std::min(points.size() - 1, static_cast<size_t>(std::floor(quantile * (points.size() - 1))));
  std::nth_element(offsets.begin(), offsets.begin() + static_cast<std::ptrdiff_t>(k), offsets.end());
  return offsets[k];
}

}  // namespace

UnseenPartScore ScoreUnseenPart(const std::vector<Eigen::Vector3f>& input,
                                const std::vector<Eigen::Vector3f>& completed,
                                const std::vector<Eigen::Vector3f>& truth, const UnseenPartOptions& options) {
  const double seen_m = options.seen_distance_m;
  const PointGrid seen(input, static_cast<float>(std::max(seen_m, 1e-6)));
  std::vector<Eigen::Vector3f> unseen, added;
  for (const Eigen::Vector3f& p : truth) {
    if (!seen.AnyWithin(p, seen_m)) unseen.push_back(p);
  }
  for (const Eigen::Vector3f& p : completed) {
    if (!seen.AnyWithin(p, seen_m)) added.push_back(p);
  }
  UnseenPartScore score;
  score.unseen_truth = static_cast<int>(unseen.size());
  score.added = static_cast<int>(added.size());
  if (unseen.empty() || added.empty()) return score;
  const double threshold_m = options.threshold_m;
  const PointGrid near_added(added, static_cast<float>(std::max(threshold_m, 1e-6)));
  const PointGrid near_truth(truth, static_cast<float>(std::max(threshold_m, 1e-6)));
  int found = 0, right = 0;
  for (const Eigen::Vector3f& p : unseen) found += near_added.AnyWithin(p, threshold_m);
  for (const Eigen::Vector3f& p : added) right += near_truth.AnyWithin(p, threshold_m);
  score.recall = static_cast<double>(found) / unseen.size();
  score.precision = static_cast<double>(right) / added.size();
  const double sum = score.recall + score.precision;
  score.f_score = sum > 0 ? 2.0 * score.recall * score.precision / sum : 0.0;
  return score;
}

double ScaleError(const std::vector<Eigen::Vector3f>& input, const std::vector<Eigen::Vector3f>& completed,
                  const std::vector<Eigen::Vector3f>& truth, double quantile) {
  Eigen::Vector3f c = Eigen::Vector3f::Zero();
  for (const Eigen::Vector3f& p : input) c += p;
  c /= static_cast<float>(std::max<size_t>(input.size(), 1));
  const double s_truth = HalfExtent(truth, c, quantile);
  if (s_truth <= 0) return 0.0;
  return std::abs(HalfExtent(completed, c, quantile) - s_truth) / s_truth;
}

}  // namespace predrecon::spm
