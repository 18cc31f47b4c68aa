#include "core/depth_integrator.h"

#include <algorithm>
#include <chrono>
#include <atomic>
#include <cmath>
#include <limits>
#include <thread>

#include "absl/strings/str_cat.h"

namespace predrecon {

namespace {
// A voxel a ray has ended in (a surface voxel) is missed only by rays through
// its core, the central cube of this fraction of its side: rays that pass
// through the sliver of air beside a surface filling most of the voxel do not
// erase it. Seen on seed 7005: a parapet's outer face voxels, 80 % solid, were
// carved free by rays grazing down the wall, and a drone flew into it.
constexpr float kGuardedCore = 0.5f;
}  // namespace

absl::Status DepthIntegratorOptions::Validate() const {
  if (!(max_ray_length_m > 0) || !std::isfinite(max_ray_length_m)) {
    return absl::InvalidArgumentError("max_ray_length_m: must be > 0");
  }
  if (pixel_stride < 1 || pixel_stride > 64) return absl::InvalidArgumentError("pixel_stride: must be in [1, 64]");
  if (num_threads < 0 || num_threads > 64) return absl::InvalidArgumentError("num_threads: must be in [0, 64]");
  return absl::OkStatus();
}


// The rays of one frame, for the frustum sweep: a grid of rays (every
// `stride`-th pixel), each with its world direction (unit) and its length
// (to the return, or max_ray_length_m without one), and a max-pyramid of the
// lengths for rectangle queries.
struct DepthIntegrator::Sweep {
  PinholeCamera camera;
  Eigen::Matrix3d R_W_C;
  int stride = 1;
  int cols = 0, rows = 0;                  // ray grid size
  std::vector<Eigen::Vector3f> inv_dir_W;  // 1 / direction, per ray
  std::vector<float> length_m;             // per ray
  std::vector<std::vector<float>> max_pyramid;  // level k: max over 2^k x 2^k rays
  std::vector<int> level_cols;

  void BuildPyramid() {
    max_pyramid.assign(1, length_m);
    level_cols.assign(1, cols);
    int w = cols, h = rows;
    while (w > 1 || h > 1) {
      const int nw = (w + 1) / 2, nh = (h + 1) / 2;
      const std::vector<float>& prev = max_pyramid.back();
      std::vector<float> next(static_cast<std::size_t>(nw) * nh);
      for (int r = 0; r < nh; ++r) {
        for (int c = 0; c < nw; ++c) {
          float m = 0.0f;
          for (int dr = 0; dr < 2; ++dr)
            for (int dc = 0; dc < 2; ++dc) {
              const int rr = std::min(2 * r + dr, h - 1), cc = std::min(2 * c + dc, w - 1);
              m = std::max(m, prev[static_cast<std::size_t>(rr) * w + cc]);
            }
          next[static_cast<std::size_t>(r) * nw + c] = m;
        }
      }
      max_pyramid.push_back(std::move(next));
      level_cols.push_back(nw);
      w = nw;
      h = nh;
    }
  }

  // An upper bound of the ray lengths in columns [c0, c1] x rows [r0, r1].
  float MaxLength(int c0, int c1, int r0, int r1) const {
    const int span = std::max(c1 - c0, r1 - r0) + 1;
    int k = 0;
    while ((1 << k) < span) ++k;
    k = std::min<int>(k, static_cast<int>(max_pyramid.size()) - 1);
    const std::vector<float>& level = max_pyramid[k];
    const int w = level_cols[k];
    float m = 0.0f;
    for (int r = r0 >> k; r <= (r1 >> k); ++r)
      for (int c = c0 >> k; c <= (c1 >> k); ++c) m = std::max(m, level[static_cast<std::size_t>(r) * w + c]);
    return m;
  }
};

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
  const bool sweep = options_.method == DepthIntegratorOptions::Method::kFrustumSweep;
  if (sweep) {
    if (!sweep_) sweep_ = std::make_unique<Sweep>();
    sweep_->camera = cam;
    sweep_->R_W_C = R;
    sweep_->stride = stride;
    sweep_->cols = (cam.width_px + stride - 1) / stride;
    sweep_->rows = (cam.height_px + stride - 1) / stride;
    sweep_->inv_dir_W.clear();
    sweep_->length_m.clear();
  }
  for (int row = 0; row < cam.height_px; row += stride) {
    for (int col = 0; col < cam.width_px; col += stride) {
      const double d = frame.at(col, row);
      const Eigen::Vector3d ray_C = cam.Ray(col + 0.5, row + 0.5);
      const Eigen::Vector3d ray_W = R * ray_C;
      const double norm = ray_W.norm();
      double length = max_len;
      if (!(d > 0.0) || !std::isfinite(d)) {
        ends_.push_back(origin + ray_W * (max_len / norm));
        end_is_hit_.push_back(0);
      } else {
        const double range = norm * d;
        if (range > max_len) {
          ends_.push_back(origin + ray_W * (d * max_len / range));
          end_is_hit_.push_back(0);
        } else {
          ends_.push_back(origin + ray_W * d);
          end_is_hit_.push_back(1);
          length = range;
        }
      }
      if (sweep) {
        const Eigen::Vector3f dir = (ray_W / norm).cast<float>();
        sweep_->inv_dir_W.push_back(dir.cwiseInverse());
        sweep_->length_m.push_back(static_cast<float>(length));
      }
    }
  }
  if (sweep) sweep_->BuildPyramid();
  return IntegrateRays(origin, map, result, sweep ? sweep_.get() : nullptr);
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


DepthIntegrator::DepthIntegrator(DepthIntegratorOptions options) : options_(options) {}
DepthIntegrator::~DepthIntegrator() = default;
DepthIntegrator::DepthIntegrator(DepthIntegrator&&) noexcept = default;
DepthIntegrator& DepthIntegrator::operator=(DepthIntegrator&&) noexcept = default;

void DepthIntegrator::SweepFreeSpace(const Sweep& sw, const Eigen::Vector3d& origin_m, int threads, VoxelMap* map,
                                     uint32_t now, std::vector<FreeResult>* partial) {
  VoxelMap& m = *map;
  const double res = m.options_.resolution_m;
  const double h = 0.5 * res;
  const float max_len = static_cast<float>(options_.max_ray_length_m);
  const PinholeCamera& cam = sw.camera;
  const Eigen::Matrix3d R_C_W = sw.R_W_C.transpose();
  const Eigen::Matrix3d abs_R_C_W = R_C_W.cwiseAbs();
  const Eigen::Vector3d half_C = abs_R_C_W * Eigen::Vector3d::Constant(h);  // camera-frame extent of a voxel

  // Inward normals (world) of the four side planes of the view frustum, through the camera.
  const double u_lo = 0.0, u_hi = cam.width_px, v_lo = 0.0, v_hi = cam.height_px;
  const Eigen::Vector3d c00 = cam.Ray(u_lo, v_lo), c10 = cam.Ray(u_hi, v_lo), c01 = cam.Ray(u_lo, v_hi),
                        c11 = cam.Ray(u_hi, v_hi);
  Eigen::Vector3d planes[4] = {c01.cross(c00), c10.cross(c11), c00.cross(c10), c11.cross(c01)};
  const Eigen::Vector3d axis = Eigen::Vector3d::UnitZ();
  for (Eigen::Vector3d& n : planes) {
    if (n.dot(axis) < 0) n = -n;
    n = sw.R_W_C * n.normalized();
  }
  double plane_slack[4];
  for (int k = 0; k < 4; ++k) plane_slack[k] = h * planes[k].cwiseAbs().sum();

  // The candidate box: the frustum out to max_len (its border rays and, where
  // an axis direction lies inside the view, that axis), clipped to the map.
  Eigen::Vector3d lo = origin_m, hi = origin_m;
  auto extend = [&](const Eigen::Vector3d& dir_C) {
    const Eigen::Vector3d p = origin_m + sw.R_W_C * dir_C.normalized() * options_.max_ray_length_m;
    lo = lo.cwiseMin(p);
    hi = hi.cwiseMax(p);
  };
  for (int c = 0; c <= 64; ++c) {
    extend(cam.Ray(cam.width_px * c / 64.0, 0));
    extend(cam.Ray(cam.width_px * c / 64.0, cam.height_px));
    extend(cam.Ray(0, cam.height_px * c / 64.0));
    extend(cam.Ray(cam.width_px, cam.height_px * c / 64.0));
  }
  for (int a = 0; a < 3; ++a) {
    for (int sgn : {-1, 1}) {
      const Eigen::Vector3d e_C = R_C_W * (Eigen::Vector3d::Unit(a) * sgn);
      Eigen::Vector2d uv;
      if (cam.Project(e_C, &uv)) extend(e_C);
    }
  }
  // The sampled border can miss the bulge between samples: pad by a voxel and
  // the sagitta of a 1/64 arc.
  const double pad = res + options_.max_ray_length_m * 0.002;
  lo -= Eigen::Vector3d::Constant(pad);
  hi += Eigen::Vector3d::Constant(pad);
  const Eigen::Vector3i vlo = m.VoxelIndex(lo).cwiseMax(0);
  const Eigen::Vector3i vhi = m.VoxelIndex(hi).cwiseMin(m.dims_vox_ - Eigen::Vector3i::Ones());
  if ((vlo.array() > vhi.array()).any()) {
    partial->assign(1, FreeResult());
    return;
  }
  const int shift = m.block_shift_, b = m.options_.block_size_vox;
  const Eigen::Vector3i blo = vlo.array() / b, bhi = vhi.array() / b;
  std::vector<Eigen::Vector3i> blocks;
  const double block_half = 0.5 * b * res;
  const double block_radius = block_half * std::sqrt(3.0);
  for (int bz = blo.z(); bz <= bhi.z(); ++bz)
    for (int by = blo.y(); by <= bhi.y(); ++by)
      for (int bx = blo.x(); bx <= bhi.x(); ++bx) {
        const Eigen::Vector3d center =
            m.origin_m_ + (Eigen::Vector3d(bx, by, bz) * b + Eigen::Vector3d::Constant(0.5 * b)) * res;
        const Eigen::Vector3d rel = center - origin_m;
        if (rel.norm() - block_radius > options_.max_ray_length_m) continue;
        bool outside = false;
        for (int k = 0; k < 4 && !outside; ++k) {
          outside = planes[k].dot(rel) < -block_half * planes[k].cwiseAbs().sum();
        }
        if (!outside) blocks.emplace_back(bx, by, bz);
      }

  const int workers = std::max(1, std::min<int>(threads, static_cast<int>(blocks.size() / 8) + 1));
  partial->assign(workers, FreeResult());
  const int stride = sw.stride;
  const int cols = sw.cols, rows = sw.rows;
  constexpr uint8_t kUnknown = static_cast<uint8_t>(VoxelState::kUnknown);
  constexpr uint8_t kOcc = static_cast<uint8_t>(VoxelState::kOccupied);
  const float l_miss = m.l_miss_, l_min = m.l_min_, l_occ = m.l_occ_;
  const Eigen::Vector3f o = origin_m.cast<float>();

  auto process_block = [&](const Eigen::Vector3i& block, FreeResult* wr) {
    const int64_t slot = block.x() + m.block_dims_.x() * (int64_t{block.y()} + int64_t{m.block_dims_.y()} * block.z());
    int32_t index = __atomic_load_n(&m.block_table_[slot], __ATOMIC_ACQUIRE);
    VoxelMap::Block* blk = index >= 0 ? m.blocks_[index].get() : nullptr;
    for (int i = 0; i < b * b * b; ++i) {
      const Eigen::Vector3i v = block * b + Eigen::Vector3i(i & (b - 1), (i >> shift) & (b - 1), i >> (2 * shift));
      if ((v.array() >= m.dims_vox_.array()).any()) continue;
      if (blk && blk->stamp[i] == now) continue;  // an end point of this frame
      const Eigen::Vector3d center = m.origin_m_ + (v.cast<double>().array() + 0.5).matrix() * res;
      const Eigen::Vector3d rel = center - origin_m;
      // Nearest point of the voxel to the camera.
      const Eigen::Vector3d gap = (rel.cwiseAbs().array() - h).max(0.0).matrix();
      const double near_m = gap.norm();
      if (near_m > options_.max_ray_length_m) continue;
      bool outside = false;
      for (int k = 0; k < 4 && !outside; ++k) outside = planes[k].dot(rel) < -plane_slack[k];
      if (outside) continue;
      // Rays that could pass through the voxel: the projection of its
      // camera-frame bounding box.
      int c0 = 0, c1 = cols - 1, r0 = 0, r1 = rows - 1;
      const Eigen::Vector3d rel_C = R_C_W * rel;
      const double z0 = rel_C.z() - half_C.z(), z1 = rel_C.z() + half_C.z();
      if (z1 <= 0) continue;
      if (z0 > 1e-6) {
        const double x0 = rel_C.x() - half_C.x(), x1 = rel_C.x() + half_C.x();
        const double y0 = rel_C.y() - half_C.y(), y1 = rel_C.y() + half_C.y();
        const double umin = cam.fx * std::min(x0 / z0, x0 / z1) + cam.cx;
        const double umax = cam.fx * std::max(x1 / z0, x1 / z1) + cam.cx;
        const double vmin = cam.fy * std::min(y0 / z0, y0 / z1) + cam.cy;
        const double vmax = cam.fy * std::max(y1 / z0, y1 / z1) + cam.cy;
        // Ray j passes through pixel coordinate stride * j + 0.5.
        c0 = std::max(c0, static_cast<int>(std::ceil((umin - 0.5) / stride)));
        c1 = std::min(c1, static_cast<int>(std::floor((umax - 0.5) / stride)));
        r0 = std::max(r0, static_cast<int>(std::ceil((vmin - 0.5) / stride)));
        r1 = std::min(r1, static_cast<int>(std::floor((vmax - 0.5) / stride)));
        if (c0 > c1 || r0 > r1) continue;
      }
      if (sw.MaxLength(c0, c1, r0, r1) < near_m) continue;  // every ray ends before it
      // Exact: does a ray pass all the way through the voxel (leave it before its end)?
      const Eigen::Vector3f lo_f = (center.cast<float>() - o).array() - static_cast<float>(h);
      const Eigen::Vector3f hi_f = (center.cast<float>() - o).array() + static_cast<float>(h);
      // A voxel a ray has ended in takes a miss only from a ray through its
      // inner half (kGuardedCore): rays that graze its edge do not erase a
      // surface that fills the rest of it.
      const bool guarded = blk != nullptr && blk->hit[i] != 0;
      const Eigen::Vector3f lo_in = (center.cast<float>() - o).array() - static_cast<float>(kGuardedCore * h);
      const Eigen::Vector3f hi_in = (center.cast<float>() - o).array() + static_cast<float>(kGuardedCore * h);
      bool visited = false;
      for (int r = r0; r <= r1 && !visited; ++r) {
        const std::size_t row = static_cast<std::size_t>(r) * cols;
        for (int c = c0; c <= c1; ++c) {
          const Eigen::Vector3f& inv = sw.inv_dir_W[row + c];
          const Eigen::Vector3f ta = lo_f.cwiseProduct(inv), tb = hi_f.cwiseProduct(inv);
          const float t_in = ta.cwiseMin(tb).maxCoeff();
          const float t_out = ta.cwiseMax(tb).minCoeff();
          if (t_out > t_in && t_out > 0.0f && t_out <= sw.length_m[row + c]) {
            if (guarded) {
              const Eigen::Vector3f ia = lo_in.cwiseProduct(inv), ib = hi_in.cwiseProduct(inv);
              if (!(ia.cwiseMax(ib).minCoeff() > ia.cwiseMin(ib).maxCoeff())) continue;
            }
            visited = true;
            break;
          }
        }
      }
      ++wr->steps;
      if (!visited) continue;
      if (!blk) {
        blk = m.GetOrAllocateBlockConcurrent(slot);
      }
      blk->stamp[i] = now;
      const uint8_t old_state = blk->state[i];
      const float l = std::max((old_state == kUnknown ? 0.0f : blk->log_odds[i]) + l_miss, l_min);
      blk->log_odds[i] = l;
      const uint8_t new_state = l >= l_occ ? kOcc : static_cast<uint8_t>(VoxelState::kFree);
      blk->state[i] = new_state;
      if (new_state != old_state) m.MarkChanged(blk);
      ++wr->updated;
      if (old_state == kOcc && new_state != kOcc) {
        --wr->occupied_delta;
        wr->freed.push_back(v);
      }
    }
  };
  (void)max_len;
  if (workers == 1) {
    for (const auto& block : blocks) process_block(block, &(*partial)[0]);
    return;
  }
  std::atomic<std::size_t> next{0};
  std::vector<std::thread> pool;
  for (int w = 0; w < workers; ++w) {
    pool.emplace_back([&, w] {
      for (std::size_t k = next.fetch_add(4); k < blocks.size(); k = next.fetch_add(4)) {
        for (std::size_t j = k; j < std::min(blocks.size(), k + 4); ++j) process_block(blocks[j], &(*partial)[w]);
      }
    });
  }
  for (auto& t : pool) t.join();
}

absl::Status DepthIntegrator::IntegrateRays(const Eigen::Vector3d& origin_m, VoxelMap* map,
                                            IntegrationResult* result, const Sweep* sweep) {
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
    if (hit) block->hit[i] = 1;
    const uint8_t new_state = l >= l_occ ? kOcc : kFree;
    block->state[i] = new_state;
    if (new_state != old_state) m.MarkChanged(block);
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
  std::vector<FreeResult> partial(workers);
  auto carve = [&](std::size_t begin, std::size_t end_index, FreeResult* wr) {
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
      const int di_y = sy * (1 << shift), di_z = sz * (1 << (2 * shift));  // (a negative value shifted is UB)
      float tmx = t_max[0], tmy = t_max[1], tmz = t_max[2];
      const float tdx = t_delta[0], tdy = t_delta[1], tdz = t_delta[2];
      VoxelMap::Block* current = nullptr;
      uint32_t* stamps = nullptr;
      uint8_t* states = nullptr;
      float* logodds = nullptr;
      const uint8_t* hits = nullptr;  // written in pass 1 only: read here without races
      int i = 0;
      // Whether the segment crosses the inner half of voxel (x, y, z) (grid units).
      auto crosses_core = [&](int cx, int cy, int cz) {
        const float lo[3] = {cx + 0.5f - 0.5f * kGuardedCore, cy + 0.5f - 0.5f * kGuardedCore,
                             cz + 0.5f - 0.5f * kGuardedCore};
        float t_in = -std::numeric_limits<float>::infinity(), t_out = std::numeric_limits<float>::infinity();
        for (int a = 0; a < 3; ++a) {
          if (d[a] == 0.0f) {
            if (s[a] < lo[a] || s[a] > lo[a] + kGuardedCore) return false;
            continue;
          }
          float ta = (lo[a] - s[a]) / d[a], tb = (lo[a] + kGuardedCore - s[a]) / d[a];
          if (ta > tb) std::swap(ta, tb);
          t_in = std::max(t_in, ta);
          t_out = std::min(t_out, tb);
        }
        return t_out > t_in && t_out > 0.0f;
      };
      auto reblock = [&] {
        VoxelMap::Block* blk =
            m.GetOrAllocateBlockConcurrent((x >> shift) + bdx * ((y >> shift) + bdy * (z >> shift)));
        current = blk;
        stamps = blk->stamp.data();
        states = blk->state.data();
        logodds = blk->log_odds.data();
        hits = blk->hit.data();
        i = (x & mask) | ((y & mask) << shift) | ((z & mask) << (2 * shift));
      };
      reblock();
      for (int k = 0;;) {
        if (__atomic_load_n(&stamps[i], __ATOMIC_RELAXED) != now && (hits[i] == 0 || crosses_core(x, y, z)) &&
            __atomic_exchange_n(&stamps[i], now, __ATOMIC_RELAXED) != now) {
          const uint8_t old_state = states[i];
          const float l = std::max((old_state == kUnknown ? 0.0f : logodds[i]) + l_miss, l_min);
          logodds[i] = l;
          const uint8_t new_state = l >= l_occ ? kOcc : kFree;
          states[i] = new_state;
          if (new_state != old_state) m.MarkChanged(current);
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
  if (sweep != nullptr) {
    SweepFreeSpace(*sweep, origin_m, threads, &m, now, &partial);
  } else if (workers == 1) {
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
  for (FreeResult& wr : partial) {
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
