#include "core/depth_integrator.h"

#include <algorithm>
#include <chrono>
#include <atomic>
#include <cmath>
#include <limits>
#include <thread>

#include "absl/strings/str_cat.h"

namespace predrecon {

absl::Status DepthIntegratorOptions::Validate() const {
  if (!(max_ray_length_m > 0) || !std::isfinite(max_ray_length_m)) {
    return absl::InvalidArgumentError("max_ray_length_m: must be > 0");
  }
  if (pixel_stride < 1 || pixel_stride > 64) return absl::InvalidArgumentError("pixel_stride: must be in [1, 64]");
  if (num_threads < 0 || num_threads > 64) return absl::InvalidArgumentError("num_threads: must be in [0, 64]");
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

  const auto t_hits = std::chrono::steady_clock::now();
  out.hit_seconds = std::chrono::duration<double>(t_hits - t0).count();

  // Pass 2: free space along each ray, the end voxel excluded (3-D DDA), on
  // several threads. A voxel is claimed for this frame by exchanging its
  // stamp; the claiming thread alone updates it.
  const Eigen::Vector3f s = ((origin_m - m.origin_m_) * m.inv_resolution_).cast<float>();
  const int threads = options_.num_threads > 0
                          ? options_.num_threads
                          : static_cast<int>(std::clamp(std::thread::hardware_concurrency(), 1u, 8u));
  const int workers = static_cast<int>(std::min<std::size_t>(threads, std::max<std::size_t>(1, ends_.size() / 4096)));
  struct WorkerResult {
    int64_t updated = 0, occupied_delta = 0, steps = 0;
    std::vector<Eigen::Vector3i> freed;
  };
  std::vector<WorkerResult> partial(workers);
  auto carve = [&](std::size_t begin, std::size_t end_index, WorkerResult* wr) {
    const float dims[3] = {static_cast<float>(dx), static_cast<float>(dy), static_cast<float>(dz)};
    const int dim[3] = {dx, dy, dz};
    for (std::size_t r = begin; r < end_index; ++r) {
      const Eigen::Vector3f e = ((ends_[r] - m.origin_m_) * m.inv_resolution_).cast<float>();
      const Eigen::Vector3f d = e - s;
      // Clip the segment s + t d, t in [0, 1], to the grid box [0, dims).
      float t0c = 0.0f, t1c = 1.0f;
      bool outside = false;
      for (int a = 0; a < 3 && !outside; ++a) {
        if (d[a] == 0.0f) {
          outside = s[a] < 0.0f || s[a] >= dims[a];
          continue;
        }
        float ta = (0.0f - s[a]) / d[a], tb = (dims[a] - s[a]) / d[a];
        if (ta > tb) std::swap(ta, tb);
        t0c = std::max(t0c, ta);
        t1c = std::min(t1c, tb);
        outside = t0c > t1c;
      }
      if (outside) continue;
      const bool clipped_end = t1c < 1.0f;
      const Eigen::Vector3f a0 = s + d * t0c;
      const Eigen::Vector3f a1 = s + d * t1c;
      int v[3], ve[3], step[3];
      float t_max[3], t_delta[3];
      for (int a = 0; a < 3; ++a) {
        const int hi = dim[a] - 1;
        v[a] = std::clamp(static_cast<int>(std::floor(a0[a])), 0, hi);
        ve[a] = std::clamp(static_cast<int>(std::floor(a1[a])), 0, hi);
        if (d[a] > 0) {
          step[a] = 1;
          t_delta[a] = 1.0f / d[a];
          t_max[a] = (v[a] + 1 - s[a]) * t_delta[a];
        } else if (d[a] < 0) {
          step[a] = -1;
          t_delta[a] = -1.0f / d[a];
          t_max[a] = (s[a] - v[a]) * t_delta[a];
        } else {
          step[a] = 0;
          t_delta[a] = t_max[a] = std::numeric_limits<float>::infinity();
        }
      }
      int n = std::abs(ve[0] - v[0]) + std::abs(ve[1] - v[1]) + std::abs(ve[2] - v[2]);
      if (clipped_end) ++n;  // the boundary voxel is not an end point: carve it too
      if (n == 0) continue;
      wr->steps += n;
      // The walk keeps everything in registers: the voxel, its index inside
      // the cached block, and the block's arrays, which change only when the
      // walk crosses a block border.
      int x = v[0], y = v[1], z = v[2];
      const int sx = step[0], sy = step[1], sz = step[2];
      const int wrap_x = sx > 0 ? 0 : mask, wrap_y = sy > 0 ? 0 : mask, wrap_z = sz > 0 ? 0 : mask;
      const int di_y = sy << shift, di_z = sz << (2 * shift);
      float tmx = t_max[0], tmy = t_max[1], tmz = t_max[2];
      const float tdx = t_delta[0], tdy = t_delta[1], tdz = t_delta[2];
      uint32_t* stamps = nullptr;
      uint8_t* states = nullptr;
      float* logodds = nullptr;
      int i = 0;
      auto reblock = [&] {
        VoxelMap::Block* blk =
            m.GetOrAllocateBlockConcurrent((x >> shift) + bdx * ((y >> shift) + bdy * (z >> shift)));
        stamps = blk->stamp.data();
        states = blk->state.data();
        logodds = blk->log_odds.data();
        i = (x & mask) | ((y & mask) << shift) | ((z & mask) << (2 * shift));
      };
      reblock();
      for (int k = 0;;) {
        if (__atomic_load_n(&stamps[i], __ATOMIC_RELAXED) != now &&
            __atomic_exchange_n(&stamps[i], now, __ATOMIC_RELAXED) != now) {
          const uint8_t old_state = states[i];
          const float l = std::max((old_state == kUnknown ? 0.0f : logodds[i]) + l_miss, l_min);
          logodds[i] = l;
          const uint8_t new_state = l >= l_occ ? kOcc : kFree;
          states[i] = new_state;
          ++wr->updated;
          if (old_state == kOcc && new_state != kOcc) {
            --wr->occupied_delta;
            wr->freed.emplace_back(x, y, z);
          }
        }
        if (++k == n) break;
        // Rounding can step one voxel past the clipped box: stop there.
        if (tmx < tmy && tmx < tmz) {
          x += sx;
          tmx += tdx;
          if (static_cast<unsigned>(x) >= static_cast<unsigned>(dx)) break;
          if ((x & mask) == wrap_x) reblock(); else i += sx;
        } else if (tmy < tmz) {
          y += sy;
          tmy += tdy;
          if (static_cast<unsigned>(y) >= static_cast<unsigned>(dy)) break;
          if ((y & mask) == wrap_y) reblock(); else i += di_y;
        } else {
          z += sz;
          tmz += tdz;
          if (static_cast<unsigned>(z) >= static_cast<unsigned>(dz)) break;
          if ((z & mask) == wrap_z) reblock(); else i += di_z;
        }
      }
    }
  };
  if (workers == 1) {
    carve(0, ends_.size(), &partial[0]);
  } else {
    std::vector<std::thread> pool;
    // Interleaved chunks balance near and far rays across threads.
    std::atomic<std::size_t> next{0};
    constexpr std::size_t kChunk = 2048;
    for (int w = 0; w < workers; ++w) {
      pool.emplace_back([&, w] {
        for (std::size_t b = next.fetch_add(kChunk); b < ends_.size(); b = next.fetch_add(kChunk)) {
          carve(b, std::min(ends_.size(), b + kChunk), &partial[w]);
        }
      });
    }
    for (auto& t : pool) t.join();
  }
  for (WorkerResult& wr : partial) {
    out.voxels_updated += wr.updated;
    out.voxel_visits += wr.steps;
    m.occupied_count_ += wr.occupied_delta;
    out.newly_freed.insert(out.newly_freed.end(), wr.freed.begin(), wr.freed.end());
  }
  std::sort(out.newly_freed.begin(), out.newly_freed.end(), [&](const Eigen::Vector3i& a, const Eigen::Vector3i& b) {
    return m.LinearIndex(a) < m.LinearIndex(b);
  });
  (void)kFree;
  out.rays = static_cast<int64_t>(ends_.size());
  out.free_seconds = std::chrono::duration<double>(std::chrono::steady_clock::now() - t_hits).count();
  m.BumpVersion();
  out.seconds = std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count();
  return absl::OkStatus();
}

}  // namespace predrecon
