// Point-mass UAV with limits, and its collision checks by ray casting.
#include "sim/uav.h"

#include <algorithm>
#include <cmath>

#include "absl/strings/str_cat.h"

namespace predrecon::sim {
namespace {

Eigen::Vector3d ClampNorm(const Eigen::Vector3d& v, double max_norm) {
  const double n = v.norm();
  return n > max_norm ? Eigen::Vector3d(v * (max_norm / n)) : v;
}

}  // namespace

absl::Status UavLimits::Validate() const {
  auto positive = [](double v) { return std::isfinite(v) && v > 0; };
  if (!positive(v_max_mps)) return absl::InvalidArgumentError("UavLimits.v_max_mps must be positive and finite");
  if (!positive(a_max_mps2)) return absl::InvalidArgumentError("UavLimits.a_max_mps2 must be positive and finite");
  if (!positive(yaw_rate_max_radps)) {
    return absl::InvalidArgumentError("UavLimits.yaw_rate_max_radps must be positive and finite");
  }
  if (!positive(radius_m)) return absl::InvalidArgumentError("UavLimits.radius_m must be positive and finite");
  if (!positive(position_gain_per_s)) {
    return absl::InvalidArgumentError("UavLimits.position_gain_per_s must be positive and finite");
  }
  return absl::OkStatus();
}

absl::StatusOr<Uav> Uav::Create(const UavState& initial, const UavLimits& limits, const Renderer* world) {
  if (absl::Status s = limits.Validate(); !s.ok()) return s;
  if (!initial.position_m.allFinite() || !initial.velocity_mps.allFinite() || !std::isfinite(initial.yaw_rad) ||
      !std::isfinite(initial.time_s)) {
    return absl::InvalidArgumentError("Uav: the initial state is not finite");
  }
  UavState s = initial;
  s.yaw_rad = NormalizeAngle(s.yaw_rad);
  s.velocity_mps = ClampNorm(s.velocity_mps, limits.v_max_mps);
  return Uav(s, limits, world);
}

std::optional<RayHit> Uav::CheckMotion(const Eigen::Vector3d& from, const Eigen::Vector3d& to) const {
  if (world_ == nullptr) return std::nullopt;
  const double r = limits_.radius_m;
  std::optional<RayHit> nearest;
  auto consider = [&](const std::optional<RayHit>& h) {
    if (h && (!nearest || h->distance_m < nearest->distance_m)) nearest = h;
  };
  // The swept sphere: the centre ray (reaching r past the end) and four rays
  // offset by r across the motion.
  const Eigen::Vector3d delta = to - from;
  const double len = delta.norm();
  if (len > 1e-9) {
    const Eigen::Vector3d d = delta / len;
    const Eigen::Vector3d e1 = d.unitOrthogonal();
    const Eigen::Vector3d e2 = d.cross(e1);
    consider(world_->Raycast(from, d, len + r));
    for (const Eigen::Vector3d& off : {e1, Eigen::Vector3d(-e1), e2, Eigen::Vector3d(-e2)}) {
      consider(world_->Raycast(from + r * off, d, len));
    }
  }
  // The body sphere at the end: 14 rays of length r (axes and diagonals).
  static const double k = 1.0 / std::sqrt(3.0);
  static const Eigen::Vector3d kDirs[14] = {{1, 0, 0},  {-1, 0, 0}, {0, 1, 0},   {0, -1, 0},  {0, 0, 1},
                                            {0, 0, -1}, {k, k, k},  {k, k, -k},  {k, -k, k},  {k, -k, -k},
                                            {-k, k, k}, {-k, k, -k}, {-k, -k, k}, {-k, -k, -k}};
  for (const auto& d : kDirs) consider(world_->Raycast(to, d, r));
  return nearest;
}

absl::Status Uav::Step(double dt_s, const ReferencePoint& ref) {
  if (!(dt_s > 0 && dt_s <= 1.0)) return absl::InvalidArgumentError(absl::StrCat("Uav::Step: dt_s ", dt_s, " not in (0, 1]"));
  if (!ref.position_m.allFinite() || !ref.velocity_mps.allFinite() || !std::isfinite(ref.yaw_rad)) {
    return absl::InvalidArgumentError("Uav::Step: the reference is not finite");
  }
  const UavLimits& L = limits_;
  // Position loop with braking: never ask for more speed than lets the drone
  // stop at the reference within a_max.
  const Eigen::Vector3d error = ref.position_m - state_.position_m;
  const double dist = error.norm();
  Eigen::Vector3d v_des = ref.velocity_mps;
  if (dist > 1e-9) {
    const double speed = std::min(L.position_gain_per_s * dist, std::sqrt(2.0 * L.a_max_mps2 * dist));
    v_des += error / dist * speed;
  }
  v_des = ClampNorm(v_des, L.v_max_mps);
  const Eigen::Vector3d dv = ClampNorm(v_des - state_.velocity_mps, L.a_max_mps2 * dt_s);
  const Eigen::Vector3d v_new = ClampNorm(state_.velocity_mps + dv, L.v_max_mps);
  const Eigen::Vector3d p_old = state_.position_m;
  const Eigen::Vector3d p_new = p_old + v_new * dt_s;
  const double dyaw = std::clamp(NormalizeAngle(ref.yaw_rad - state_.yaw_rad), -L.yaw_rate_max_radps * dt_s,
                                 L.yaw_rate_max_radps * dt_s);
  state_.position_m = p_new;
  state_.velocity_mps = v_new;
  state_.yaw_rad = NormalizeAngle(state_.yaw_rad + dyaw);
  state_.time_s += dt_s;

  const std::optional<RayHit> hit = CheckMotion(p_old, p_new);
  if (hit && !in_collision_) {
    Collision c;
    c.time_s = state_.time_s;
    c.position_m = p_new;
    c.surface_point_m = hit->point_W;
    c.surface_normal = hit->normal_W;
    c.material_id = hit->material_id;
    c.is_ground = hit->is_ground;
    collisions_.push_back(c);
  }
  in_collision_ = hit.has_value();
  return absl::OkStatus();
}

absl::Status Uav::Follow(const Reference& reference, double duration_s, double dt_s) {
  if (!reference) return absl::InvalidArgumentError("Uav::Follow: empty reference");
  if (!(duration_s >= 0) || !std::isfinite(duration_s)) {
    return absl::InvalidArgumentError("Uav::Follow: duration_s must be finite and >= 0");
  }
  const double end = state_.time_s + duration_s;
  while (state_.time_s < end - 1e-9) {
    const double dt = std::min(dt_s, end - state_.time_s);
    if (absl::Status s = Step(dt, reference(state_.time_s + dt)); !s.ok()) return s;
  }
  return absl::OkStatus();
}

absl::Status Uav::FlyTo(const Pose4& goal, double max_time_s, double dt_s, double tolerance_m) {
  if (!goal.position_m.allFinite() || !std::isfinite(goal.yaw_rad)) {
    return absl::InvalidArgumentError("Uav::FlyTo: the goal is not finite");
  }
  ReferencePoint ref;
  ref.position_m = goal.position_m;
  ref.yaw_rad = goal.yaw_rad;
  const double end = state_.time_s + max_time_s;
  auto arrived = [&]() {
    return (state_.position_m - goal.position_m).norm() <= tolerance_m && state_.velocity_mps.norm() < 0.05 &&
           YawDistance(state_.yaw_rad, goal.yaw_rad) < 0.02;
  };
  while (!arrived()) {
    if (state_.time_s >= end) {
      return absl::DeadlineExceededError(absl::StrCat("Uav::FlyTo: ", (state_.position_m - goal.position_m).norm(),
                                                      " m from the goal after ", max_time_s, " s"));
    }
    if (absl::Status s = Step(dt_s, ref); !s.ok()) return s;
  }
  return absl::OkStatus();
}

}  // namespace predrecon::sim
