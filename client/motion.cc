#include "client/motion.h"

#include <algorithm>
#include <cmath>

#include "absl/strings/str_format.h"
#include "core/proto_convert.h"

namespace predrecon::client {

TakeOffSequence TakeOffPoses(const v1::MissionConfig& config, const VehicleLimits& limits, const Pose4& start,
                             double t0_s, double takeoff_height_m, double initial_look_rad) {
  const Bounds3d target = FromProto(config.target_bounds());
  const double min_h = config.ground_height_m() + config.min_height_m();
  double h = takeoff_height_m > 0 ? takeoff_height_m
                                  : std::clamp(config.ground_height_m() + 0.4 * target.sizes().z(), min_h + 0.5,
                                               config.ground_height_m() + 6.0);
  h = std::min(h, FromProto(config.flight_bounds()).max().z() - 1.0);
  TakeOffSequence out;
  out.height_m = h;
  std::vector<TimedPose>& poses = out.poses;
  double t = t0_s;
  poses.push_back({t, start});
  Pose4 up = start;
  up.position_m.z() = h;
  t += std::max(0.5, std::abs(h - start.position_m.z()) / (0.6 * limits.v_max_mps));
  poses.push_back({t, up});
  // The yaw sweep: to one side, to the other, back, in steps of at most 1 rad.
  const double rate = 0.8 * limits.yaw_rate_max_radps;
  const double half = 0.5 * initial_look_rad;
  double yaw = start.yaw_rad;
  for (double target_offset : {half, -half, 0.0}) {
    const double goal = start.yaw_rad + target_offset;
    while (std::abs(goal - yaw) > 1e-9) {
      const double step = std::clamp(goal - yaw, -1.0, 1.0);
      yaw += step;
      t += std::abs(step) / rate;
      Pose4 p = up;
      p.yaw_rad = NormalizeAngle(yaw);
      poses.push_back({t, p});
    }
  }
  return out;
}

Eigen::Vector3d AppendOrbit(const v1::MissionConfig& config, const OrbitOptions& orbit, const VehicleLimits& limits,
                            std::vector<TimedPose>* poses, std::string* description) {
  double t_s = poses->back().time_s;
  double* t = &t_s;
  const Bounds3d target = FromProto(config.target_bounds());
  const Bounds3d flight = FromProto(config.flight_bounds());
  // Inside the flight bounds, 1 m clear of their sides.
  const double room = std::min({target.min().x() - flight.min().x(), flight.max().x() - target.max().x(),
                                target.min().y() - flight.min().y(), flight.max().y() - target.max().y()});
  const double d = std::max(1.0, std::min(orbit.standoff_m, room - 1.0));
  const double z = std::clamp(config.ground_height_m() + orbit.height_share * target.sizes().z(),
                              config.ground_height_m() + config.min_height_m() + 0.5, flight.max().z() - 1.0);
  const double w = target.sizes().x(), l = target.sizes().y();
  const double x0 = target.min().x(), x1 = target.max().x(), y0 = target.min().y(), y1 = target.max().y();
  const double arc = 0.5 * M_PI * d;
  const double length = 2 * (w + l) + 4 * arc;
  // The loop by arc length from (x0, y0 - d), anticlockwise; yaw faces the footprint.
  auto at = [&](double s_m) -> Pose4 {
    s_m = std::fmod(std::fmod(s_m, length) + length, length);
    const double edges[4] = {w, l, w, l};
    const Eigen::Vector2d corners[4] = {{x1, y0}, {x1, y1}, {x0, y1}, {x0, y0}};
    const Eigen::Vector2d starts[4] = {{x0, y0 - d}, {x1 + d, y0}, {x1, y1 + d}, {x0 - d, y1}};
    const Eigen::Vector2d dirs[4] = {{1, 0}, {0, 1}, {-1, 0}, {0, -1}};
    Pose4 p;
    for (int k = 0; k < 4; ++k) {
      const double a0 = -0.5 * M_PI + 0.5 * M_PI * k;  // outward normal of edge k
      if (s_m <= edges[k]) {
        const Eigen::Vector2d xy = starts[k] + dirs[k] * s_m;
        p.position_m = {xy.x(), xy.y(), z};
        p.yaw_rad = NormalizeAngle(a0 + M_PI);
        return p;
      }
      s_m -= edges[k];
      if (s_m <= arc) {
        const double a = a0 + s_m / d;
        const Eigen::Vector2d xy = corners[k] + d * Eigen::Vector2d(std::cos(a), std::sin(a));
        p.position_m = {xy.x(), xy.y(), z};
        p.yaw_rad = NormalizeAngle(a + M_PI);
        return p;
      }
      s_m -= arc;
    }
    p.position_m = {x0, y0 - d, z};  // s_m == length up to rounding
    p.yaw_rad = 0.5 * M_PI;
    return p;
  };
  const Eigen::Vector3d from = poses->back().pose.position_m;
  double s0 = 0.0, best = 1e18;
  for (double s_m = 0.0; s_m < length; s_m += 0.25) {
    const double dist = (at(s_m).position_m - from).norm();
    if (dist < best) best = dist, s0 = s_m;
  }
  const double v = orbit.speed_share * limits.v_max_mps;
  const double yaw_rate = 0.8 * limits.yaw_rate_max_radps;
  Pose4 last = poses->back().pose;
  auto add = [&](const Pose4& p) {
    const double dt = std::max({(p.position_m - last.position_m).norm() / v,
                                std::abs(NormalizeAngle(p.yaw_rad - last.yaw_rad)) / yaw_rate, 1e-3});
    *t += dt;
    poses->push_back({*t, p});
    last = p;
  };
  add(at(s0));
  const double step = 0.5;
  for (double s_m = step; s_m <= length + 1e-9; s_m += step) add(at(s0 + s_m));
  *description = (absl::StrFormat("predefined orbit: %.0f m at %.1f m from the building's footprint, %.1f m high", length, d, z));
  return last.position_m;
}

}  // namespace predrecon::client
