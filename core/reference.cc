#include "core/reference.h"

#include <algorithm>
#include <cmath>

#include "absl/status/status.h"
#include "absl/strings/str_cat.h"

namespace predrecon {

absl::StatusOr<Reference> MakeReference(std::vector<TimedPose> poses) {
  if (poses.empty()) return absl::InvalidArgumentError("MakeReference: no poses");
  for (std::size_t i = 0; i < poses.size(); ++i) {
    if (!std::isfinite(poses[i].time_s) || !poses[i].pose.position_m.allFinite() ||
        !std::isfinite(poses[i].pose.yaw_rad)) {
      return absl::InvalidArgumentError(absl::StrCat("MakeReference: pose ", i, " is not finite"));
    }
    if (i > 0 && !(poses[i].time_s > poses[i - 1].time_s)) {
      return absl::InvalidArgumentError(absl::StrCat("MakeReference: time of pose ", i, " (", poses[i].time_s,
                                                     " s) does not follow ", poses[i - 1].time_s, " s"));
    }
  }
  return Reference([poses = std::move(poses)](double t) {
    ReferencePoint r;
    if (t <= poses.front().time_s || poses.size() == 1) {
      const auto& p = t <= poses.front().time_s ? poses.front() : poses.back();
      r.position_m = p.pose.position_m;
      r.yaw_rad = p.pose.yaw_rad;
      return r;
    }
    if (t >= poses.back().time_s) {
      r.position_m = poses.back().pose.position_m;
      r.yaw_rad = poses.back().pose.yaw_rad;
      return r;
    }
    const auto it = std::upper_bound(poses.begin(), poses.end(), t,
                                     [](double time, const TimedPose& p) { return time < p.time_s; });
    const TimedPose& b = *it;
    const TimedPose& a = *(it - 1);
    const double dt = b.time_s - a.time_s;
    const double s = (t - a.time_s) / dt;
    r.position_m = a.pose.position_m + s * (b.pose.position_m - a.pose.position_m);
    r.velocity_mps = (b.pose.position_m - a.pose.position_m) / dt;
    r.yaw_rad = NormalizeAngle(a.pose.yaw_rad + s * NormalizeAngle(b.pose.yaw_rad - a.pose.yaw_rad));
    return r;
  });
}

Reference HoldReference(const Pose4& pose) {
  return [pose](double) {
    ReferencePoint r;
    r.position_m = pose.position_m;
    r.yaw_rad = pose.yaw_rad;
    return r;
  };
}

}  // namespace predrecon
