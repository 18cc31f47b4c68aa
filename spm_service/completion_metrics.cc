#include "spm_service/completion_metrics.h"

#include <algorithm>
#include <cmath>
#include <cstdint>

#include "absl/container/flat_hash_map.h"

namespace predrecon::spm {
namespace {

// Points hashed into cubes of the query radius: "is any point within r?"
// looks at the 27 cubes around the query.
class RadiusIndex {
 public:
  RadiusIndex(const std::vector<Eigen::Vector3f>& points, double radius)
      : points_(points), radius_(std::max(radius, 1e-6)) {
    for (size_t i = 0; i < points.size(); ++i) cells_[Key(Cell(points[i]))].push_back(static_cast<int>(i));
  }

  bool AnyWithin(const Eigen::Vector3f& q) const {
    const Eigen::Vector3i c = Cell(q);
    const float r2 = static_cast<float>(radius_ * radius_);
    for (int dx = -1; dx <= 1; ++dx) {
      for (int dy = -1; dy <= 1; ++dy) {
        for (int dz = -1; dz <= 1; ++dz) {
          auto it = cells_.find(Key(c + Eigen::Vector3i(dx, dy, dz)));
          if (it == cells_.end()) continue;
          for (int i : it->second) {
            if ((points_[i] - q).squaredNorm() <= r2) return true;
          }
        }
      }
    }
    return false;
  }

 private:
  Eigen::Vector3i Cell(const Eigen::Vector3f& p) const {
    return Eigen::Vector3i(static_cast<int>(std::floor(p.x() / radius_)), static_cast<int>(std::floor(p.y() / radius_)),
                           static_cast<int>(std::floor(p.z() / radius_)));
  }
  static int64_t Key(const Eigen::Vector3i& c) {
    return (static_cast<int64_t>(c.x()) & 0x1FFFFF) | ((static_cast<int64_t>(c.y()) & 0x1FFFFF) << 21) |
           ((static_cast<int64_t>(c.z()) & 0x1FFFFF) << 42);
  }

  const std::vector<Eigen::Vector3f>& points_;
  const double radius_;
  absl::flat_hash_map<int64_t, std::vector<int>> cells_;
};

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
  const RadiusIndex seen(input, options.seen_distance_m);
  std::vector<Eigen::Vector3f> unseen, added;
  for (const Eigen::Vector3f& p : truth) {
    if (!seen.AnyWithin(p)) unseen.push_back(p);
  }
  for (const Eigen::Vector3f& p : completed) {
    if (!seen.AnyWithin(p)) added.push_back(p);
  }
  UnseenPartScore score;
  score.unseen_truth = static_cast<int>(unseen.size());
  score.added = static_cast<int>(added.size());
  if (unseen.empty() || added.empty()) return score;
  const RadiusIndex near_added(added, options.threshold_m);
  const RadiusIndex near_truth(truth, options.threshold_m);
  int found = 0, right = 0;
  for (const Eigen::Vector3f& p : unseen) found += near_added.AnyWithin(p);
  for (const Eigen::Vector3f& p : added) right += near_truth.AnyWithin(p);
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
