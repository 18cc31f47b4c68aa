#include "core/depth_integrator.h"

#include <algorithm>
#include <chrono>
#include <cmath>

#include "absl/strings/str_cat.h"

namespace predrecon {

absl::Status DepthIntegratorOptions::Validate() const {
  if (!(max_ray_length_m > 0) || !std::isfinite(max_ray_length_m)) {
    return absl::InvalidArgumentError("max_ray_length_m: must be > 0");
  }
  if (pixel_stride < 1 || pixel_stride > 64) return absl::InvalidArgumentError("pixel_stride: must be in [1, 64]");
  return absl::OkStatus();
}

absl::Status DepthIntegrator::Integrate(const DepthFrame& frame, VoxelMap* map, IntegrationResult* result) {
  if (absl::Status s = options_.Validate(); !s.ok()) return s;
  const PinholeCamera& cam = frame.camera;
  if (cam.width_px <= 0 || cam.height_px <= 0 ||
      frame.depth_m.size() != static_cast<std::size_t>(cam.width_px) * cam.height_px) {
    return absl::InvalidArgumentError(absl::StrCat("frame.depth_m: ", frame.depth_m.size(), " values for a ",
                                                   cam.width_px, " x ", cam.height_px, " camera"));
  }
  const Eigen::Vector3d origin = frame.T_W_C.translation();
  const Eigen::Matrix3d R = frame.T_W_C.linear();
  const int stride = options_.pixel_stride;
  ends_.clear();
  end_is_hit_.clear();
  ends_.reserve(static_cast<std::size_t>(cam.pixel_count() / (stride * stride) + 1));
  const double max_len = options_.max_ray_length_m;
  for (int row = 0; row < cam.height_px; row += stride) {
    for (int col = 0; col < cam.width_px; col += stride) {
      const double d = frame.at(col, row);
      const Eigen::Vector3d ray_C = cam.Ray(col + 0.5, row + 0.5);
      const Eigen::Vector3d ray_W = R * ray_C;
      if (!(d > 0.0) || !std::isfinite(d)) {
        ends_.push_back(origin + ray_W.normalized() * max_len);
        end_is_hit_.push_back(0);
        continue;
      }
      const Eigen::Vector3d p = origin + ray_W * d;
      const double range = ray_W.norm() * d;
      if (range > max_len) {
        ends_.push_back(origin + ray_W * (d * max_len / range));
        end_is_hit_.push_back(0);
      } else {
        ends_.push_back(p);
        end_is_hit_.push_back(1);
      }
    }
  }
  return IntegrateRays(origin, map, result);
}

absl::Status DepthIntegrator::IntegratePoints(const std::vector<Eigen::Vector3f>& points_m,
                                              const Eigen::Vector3d& origin_m, VoxelMap* map,
                                              IntegrationResult* result) {
  if (absl::Status s = options_.Validate(); !s.ok()) return s;
  if (!origin_m.allFinite()) return absl::InvalidArgumentError("origin_m: must be finite");
  ends_.clear();
  end_is_hit_.clear();
  const double max_len = options_.max_ray_length_m;
  for (const Eigen::Vector3f& pf : points_m) {
    const Eigen::Vector3d p = pf.cast<double>();
    if (!p.allFinite()) continue;
    const double range = (p - origin_m).norm();
    if (range > max_len) {
      ends_.push_back(origin_m + (p - origin_m) * (max_len / range));
      end_is_hit_.push_back(0);
    } else {
      ends_.push_back(p);
      end_is_hit_.push_back(1);
    }
  }
  return IntegrateRays(origin_m, map, result);
}

absl::Status DepthIntegrator::IntegrateRays(const Eigen::Vector3d& origin_m, VoxelMap* map,
                                            IntegrationResult* result) {
  const auto t0 = std::chrono::steady_clock::now();
  IntegrationResult local;
  IntegrationResult& out = result ? *result : local;
  out = IntegrationResult();
  VoxelMap& m = *map;
  const uint32_t stamp = ++m.stamp_;
  if (stamp == 0) {  // wrapped: clear every stamp once every 2^32 frames
    for (auto& b : m.blocks_) std::fill(b->stamp.begin(), b->stamp.end(), 0u);
    m.stamp_ = 1;
  }
  const uint32_t now = m.stamp_;
  const Eigen::Vector3f camera = origin_m.cast<float>();
  const int shift = m.block_shift_, mask = m.options_.block_size_vox - 1;
  const int64_t bdx = m.block_dims_.x(), bdy = m.block_dims_.y();
  const int dx = m.dims_vox_.x(), dy = m.dims_vox_.y(), dz = m.dims_vox_.z();
  const float l_hit = m.l_hit_, l_miss = m.l_miss_, l_min = m.l_min_, l_max = m.l_max_, l_occ = m.l_occ_;
  constexpr uint8_t kUnknown = static_cast<uint8_t>(VoxelState::kUnknown);
  constexpr uint8_t kFree = static_cast<uint8_t>(VoxelState::kFree);
  constexpr uint8_t kOcc = static_cast<uint8_t>(VoxelState::kOccupied);

  int64_t cached_slot = -1;
  VoxelMap::Block* block = nullptr;
  // Applies one update to voxel (x, y, z), once per frame. Returns false when
  // the voxel was already updated in this frame.
  auto apply = [&](int x, int y, int z, bool hit) {
    const int64_t slot = (x >> shift) + bdx * ((y >> shift) + bdy * (z >> shift));
    if (slot != cached_slot) {
      block = m.GetOrAllocateBlock(Eigen::Vector3i(x, y, z));
      cached_slot = slot;
    }
    const int i = (x & mask) | ((y & mask) << shift) | ((z & mask) << (2 * shift));
    if (block->stamp[i] == now) return false;
    block->stamp[i] = now;
    const uint8_t old_state = block->state[i];
    float l = old_state == kUnknown ? 0.0f : block->log_odds[i];
    l = std::min(std::max(l + (hit ? l_hit : l_miss), l_min), l_max);
    block->log_odds[i] = l;
    const uint8_t new_state = l >= l_occ ? kOcc : kFree;
    block->state[i] = new_state;
    ++out.voxels_updated;
    if (new_state != old_state) {
      if (new_state == kOcc) {
        ++m.occupied_count_;
        out.newly_occupied.emplace_back(x, y, z);
      } else if (old_state == kOcc) {
        --m.occupied_count_;
        out.newly_freed.emplace_back(x, y, z);
      }
    }
    return true;
  };
  auto in_map = [&](int x, int y, int z) {
    return static_cast<unsigned>(x) < static_cast<unsigned>(dx) && static_cast<unsigned>(y) < static_cast<unsigned>(dy) &&
           static_cast<unsigned>(z) < static_cast<unsigned>(dz);
  };

  // Pass 1: end points (hits win over misses within the frame).
  for (std::size_t r = 0; r < ends_.size(); ++r) {
    if (!end_is_hit_[r]) continue;
    const Eigen::Vector3i v = m.VoxelIndex(ends_[r]);
    if (!in_map(v.x(), v.y(), v.z())) continue;
    // Every hit records its viewpoint, so a voxel that needs a few frames to
    // become occupied keeps the cameras that made it so.
    if (apply(v.x(), v.y(), v.z(), true)) m.AddObservation(v, camera);
  }

  // Pass 2: free space along each ray, the end voxel excluded (3-D DDA).
  const Eigen::Vector3d s = (origin_m - m.origin_m_) * m.inv_resolution_;
  const Eigen::Vector3i v0 = s.array().floor().cast<int>();
  for (std::size_t r = 0; r < ends_.size(); ++r) {
    const Eigen::Vector3d e = (ends_[r] - m.origin_m_) * m.inv_resolution_;
    const Eigen::Vector3i ve = e.array().floor().cast<int>();
    const Eigen::Vector3d dir = e - s;
    int v[3] = {v0.x(), v0.y(), v0.z()};
    int step[3];
    double t_max[3], t_delta[3];
    for (int a = 0; a < 3; ++a) {
      if (dir[a] > 0) {
        step[a] = 1;
        t_delta[a] = 1.0 / dir[a];
        t_max[a] = (v[a] + 1 - s[a]) * t_delta[a];
      } else if (dir[a] < 0) {
        step[a] = -1;
        t_delta[a] = -1.0 / dir[a];
        t_max[a] = (s[a] - v[a]) * t_delta[a];
      } else {
        step[a] = 0;
        t_delta[a] = t_max[a] = std::numeric_limits<double>::infinity();
      }
    }
    const int n = std::abs(ve.x() - v0.x()) + std::abs(ve.y() - v0.y()) + std::abs(ve.z() - v0.z());
    bool entered = false;
    for (int k = 0; k < n; ++k) {
      if (in_map(v[0], v[1], v[2])) {
        entered = true;
        apply(v[0], v[1], v[2], false);
      } else if (entered) {
        break;  // left the map for good
      }
      const int a = t_max[0] < t_max[1] ? (t_max[0] < t_max[2] ? 0 : 2) : (t_max[1] < t_max[2] ? 1 : 2);
      v[a] += step[a];
      t_max[a] += t_delta[a];
    }
  }
  (void)kFree;
  out.rays = static_cast<int64_t>(ends_.size());
  m.BumpVersion();
  out.seconds = std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count();
  return absl::OkStatus();
}

}  // namespace predrecon
