#include "client/path_shape.h"

#include <cmath>

namespace predrecon::client {
namespace {

// Counts the reversals of a quantity that moves by steps: the sense changes
// once the quantity has come back `threshold` from its extreme in the old
// sense.
class ReversalCounter {
 public:
  explicit ReversalCounter(double threshold) : threshold_(threshold) {}
  void Add(double value) {
    if (!started_) {
      started_ = true;
      extreme_ = start_ = value;
      return;
    }
    if (sense_ == 0) {
      if (std::abs(value - start_) >= threshold_) {
        sense_ = value > start_ ? 1 : -1;
        extreme_ = value;
      }
      return;
    }
    if ((value - extreme_) * sense_ > 0) {
      extreme_ = value;
    } else if (std::abs(value - extreme_) >= threshold_) {
      ++reversals_;
      sense_ = -sense_;
      extreme_ = value;
    }
  }
  int reversals() const { return reversals_; }

 private:
  double threshold_;
  bool started_ = false;
  int sense_ = 0;  // +1 rising, -1 falling, 0 not yet known
  double start_ = 0, extreme_ = 0;
  int reversals_ = 0;
};

}  // namespace

PathShape MeasurePathShape(const std::vector<Eigen::Vector3d>& points, const Eigen::Vector2d& centre,
                           const PathShapeOptions& options) {
  PathShape shape;
  ReversalCounter vertical(options.vertical_reversal_m), angular(options.angular_reversal_deg * M_PI / 180.0);
  double angle = 0;  // unwrapped angle round the centre
  bool have_angle = false;
  double last_raw = 0;
  for (std::size_t i = 0; i < points.size(); ++i) {
    const Eigen::Vector3d& p = points[i];
    if (i > 0) {
      const Eigen::Vector3d d = p - points[i - 1];
      shape.length_m += d.norm();
      shape.horizontal_m += d.head<2>().norm();
      (d.z() > 0 ? shape.climb_m : shape.descent_m) += std::abs(d.z());
    }
    vertical.Add(p.z());
    const Eigen::Vector2d r = p.head<2>() - centre;
    if (r.norm() < options.min_radius_m) continue;
    const double raw = std::atan2(r.y(), r.x());
    if (have_angle) {
      const double step = std::remainder(raw - last_raw, 2.0 * M_PI);
      angle += step;
      shape.turns += std::abs(step) / (2.0 * M_PI);
    }
    have_angle = true;
    last_raw = raw;
    angular.Add(angle);
  }
  shape.net_turns = angle / (2.0 * M_PI);
  shape.vertical_reversals = vertical.reversals();
  shape.angular_reversals = angular.reversals();
  return shape;
}

}  // namespace predrecon::client
