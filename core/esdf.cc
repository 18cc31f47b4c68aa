#include "core/esdf.h"

#include <chrono>
#include <cmath>
#include <limits>

#include "absl/strings/str_cat.h"

namespace predrecon {
namespace {

constexpr float kInf = std::numeric_limits<float>::infinity();

}  // namespace

// Per voxel: distance (voxel units), closest obstacle (linear voxel index or
// -1), and the links of the list of voxels that share a closest obstacle.
struct Esdf::Block {
  std::vector<float> dist;
  // Linear voxel indices (the map has < 2^31 voxels, see Create).
  std::vector<int32_t> closest;
  std::vector<int32_t> head;  // for obstacle voxels: first voxel whose closest it is
  std::vector<int32_t> prev;
  std::vector<int32_t> next;
};

absl::Status EsdfOptions::Validate() const {
  if (!(max_distance_m > 0) || !std::isfinite(max_distance_m)) {
    return absl::InvalidArgumentError("max_distance_m: must be > 0");
  }
  return absl::OkStatus();
}

absl::StatusOr<std::unique_ptr<Esdf>> Esdf::Create(const VoxelMap* map, EsdfOptions options) {
  if (absl::Status s = options.Validate(); !s.ok()) return s;
  const Eigen::Vector3i d = map->dims_vox();
  if (int64_t{d.x()} * d.y() * d.z() >= (int64_t{1} << 31)) {
    return absl::InvalidArgumentError("map: too many voxels for the ESDF");
  }
  return std::unique_ptr<Esdf>(new Esdf(map, options));
}

Esdf::Esdf(const VoxelMap* map, EsdfOptions options)
    : map_(map), options_(options), max_vox_(static_cast<float>(options.max_distance_m / map->resolution())) {
  table_.assign(map->block_table_.size(), -1);
}

Esdf::~Esdf() = default;

const Esdf::Block* Esdf::FindBlock(int64_t voxel) const {
  const int32_t index = table_[map_->BlockSlot(map_->FromLinear(voxel))];
  return index < 0 ? nullptr : blocks_[index].get();
}

Esdf::Block* Esdf::GetBlock(int64_t voxel, bool allocate) {
  int32_t& index = table_[map_->BlockSlot(map_->FromLinear(voxel))];
  if (index < 0) {
    if (!allocate) return nullptr;
    const int n = map_->block_size() * map_->block_size() * map_->block_size();
    auto b = std::make_unique<Block>();
    b->dist.assign(n, kInf);
    b->closest.assign(n, -1);
    b->head.assign(n, -1);
    b->prev.assign(n, -1);
    b->next.assign(n, -1);
    index = static_cast<int32_t>(blocks_.size());
    blocks_.push_back(std::move(b));
  }
  return blocks_[index].get();
}

float Esdf::DistVox(int64_t a, int64_t b) const {
  return static_cast<float>((map_->FromLinear(a) - map_->FromLinear(b)).cast<float>().norm());
}

void Esdf::Unlink(int64_t voxel, Block* block, int i) {
  const int64_t owner = block->closest[i];
  if (owner < 0) return;
  const int64_t p = block->prev[i], n = block->next[i];
  if (p >= 0) {
    Block* pb = GetBlock(p, false);
    pb->next[map_->VoxelInBlock(map_->FromLinear(p))] = static_cast<int32_t>(n);
  } else {
    Block* ob = GetBlock(owner, false);
    ob->head[map_->VoxelInBlock(map_->FromLinear(owner))] = static_cast<int32_t>(n);
  }
  if (n >= 0) {
    Block* nb = GetBlock(n, false);
    nb->prev[map_->VoxelInBlock(map_->FromLinear(n))] = static_cast<int32_t>(p);
  }
  block->prev[i] = block->next[i] = -1;
  block->closest[i] = -1;
}

void Esdf::SetClosest(int64_t voxel, int64_t obstacle, float dist_vox) {
  Block* b = GetBlock(voxel, true);
  const int i = map_->VoxelInBlock(map_->FromLinear(voxel));
  if (b->closest[i] != obstacle) {
    Unlink(voxel, b, i);
    Block* ob = GetBlock(obstacle, true);
    int32_t& head = ob->head[map_->VoxelInBlock(map_->FromLinear(obstacle))];
    // Re-fetch b: GetBlock(obstacle) may have grown blocks_, but blocks are
    // heap-allocated, so b stays valid.
    b->closest[i] = static_cast<int32_t>(obstacle);
    b->prev[i] = -1;
    b->next[i] = head;
    if (head >= 0) GetBlock(head, false)->prev[map_->VoxelInBlock(map_->FromLinear(head))] = static_cast<int32_t>(voxel);
    head = static_cast<int32_t>(voxel);
  }
  b->dist[i] = dist_vox;
}

int64_t Esdf::Propagate() {
  int64_t changed = 0;
  while (!queue_.empty()) {
    const int64_t v = queue_.front();
    queue_.pop_front();
    const Block* vb = FindBlock(v);
    const Eigen::Vector3i vi = map_->FromLinear(v);
    const int64_t c = vb->closest[map_->VoxelInBlock(vi)];
    if (c < 0) continue;
    const Eigen::Vector3i ci = map_->FromLinear(c);
    for (int dz = -1; dz <= 1; ++dz) {
      for (int dy = -1; dy <= 1; ++dy) {
        for (int dx = -1; dx <= 1; ++dx) {
          if (dx == 0 && dy == 0 && dz == 0) continue;
          const Eigen::Vector3i n = vi + Eigen::Vector3i(dx, dy, dz);
          if (!map_->InMap(n)) continue;
          const float d = (n - ci).cast<float>().norm();
          if (d > max_vox_) continue;
          const int64_t nl = map_->LinearIndex(n);
          Block* nb = GetBlock(nl, true);
          const int i = map_->VoxelInBlock(n);
          if (d < nb->dist[i]) {
            SetClosest(nl, c, d);
            queue_.push_back(nl);
            ++changed;
          }
        }
      }
    }
  }
  return changed;
}

EsdfUpdateStats Esdf::Update(const std::vector<Eigen::Vector3i>& newly_occupied,
                             const std::vector<Eigen::Vector3i>& newly_freed) {
  const auto t0 = std::chrono::steady_clock::now();
  EsdfUpdateStats stats;
  // Removed obstacles: clear every voxel whose closest obstacle they were.
  std::vector<int64_t> cleared;
  for (const Eigen::Vector3i& o : newly_freed) {
    if (!map_->InMap(o) || map_->IsOccupied(o)) continue;
    const int64_t ol = map_->LinearIndex(o);
    Block* ob = GetBlock(ol, false);
    if (!ob) continue;
    int64_t n = ob->head[map_->VoxelInBlock(o)];
    while (n >= 0) {
      Block* nb = GetBlock(n, false);
      const int i = map_->VoxelInBlock(map_->FromLinear(n));
      const int64_t next = nb->next[i];
      nb->closest[i] = -1;
      nb->prev[i] = nb->next[i] = -1;
      nb->dist[i] = kInf;
      cleared.push_back(n);
      n = next;
    }
    ob->head[map_->VoxelInBlock(o)] = -1;
    ++stats.removed;
  }
  // Re-seed the cleared voxels from neighbours that still have an obstacle.
  for (int64_t v : cleared) {
    const Eigen::Vector3i vi = map_->FromLinear(v);
    float best = kInf;
    int64_t best_obstacle = -1;
    for (int dz = -1; dz <= 1; ++dz) {
      for (int dy = -1; dy <= 1; ++dy) {
        for (int dx = -1; dx <= 1; ++dx) {
          const Eigen::Vector3i n = vi + Eigen::Vector3i(dx, dy, dz);
          if (!map_->InMap(n)) continue;
          const Block* nb = FindBlock(map_->LinearIndex(n));
          if (!nb) continue;
          const int64_t c = nb->closest[map_->VoxelInBlock(n)];
          if (c < 0) continue;
          const float d = (vi - map_->FromLinear(c)).cast<float>().norm();
          if (d < best) {
            best = d;
            best_obstacle = c;
          }
        }
      }
    }
    if (best_obstacle >= 0 && best <= max_vox_) {
      SetClosest(v, best_obstacle, best);
      queue_.push_back(v);
    }
  }
  // New obstacles.
  for (const Eigen::Vector3i& o : newly_occupied) {
    if (!map_->InMap(o) || !map_->IsOccupied(o)) continue;
    const int64_t ol = map_->LinearIndex(o);
    SetClosest(ol, ol, 0.0f);
    queue_.push_back(ol);
    ++stats.inserted;
  }
  stats.voxels_changed = static_cast<int64_t>(cleared.size()) + Propagate();
  stats.seconds = std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count();
  return stats;
}

EsdfUpdateStats Esdf::Rebuild() {
  table_.assign(table_.size(), -1);
  blocks_.clear();
  queue_.clear();
  return Update(map_->OccupiedVoxels(), {});
}

double Esdf::VoxelDistance(const Eigen::Vector3i& v) const {
  if (!map_->InMap(v)) return options_.max_distance_m;
  const Block* b = FindBlock(map_->LinearIndex(v));
  if (!b) return options_.max_distance_m;
  const float d = b->dist[map_->VoxelInBlock(v)];
  return d > max_vox_ ? options_.max_distance_m : d * map_->resolution();
}

bool Esdf::ClosestObstacle(const Eigen::Vector3i& v, Eigen::Vector3i* obstacle) const {
  if (!map_->InMap(v)) return false;
  const Block* b = FindBlock(map_->LinearIndex(v));
  if (!b) return false;
  const int64_t c = b->closest[map_->VoxelInBlock(v)];
  if (c < 0) return false;
  *obstacle = map_->FromLinear(c);
  return true;
}

double Esdf::Distance(const Eigen::Vector3d& p_m, Eigen::Vector3d* gradient) const {
  // Trilinear interpolation between the 8 voxel centres around p.
  const double res = map_->resolution();
  const Eigen::Vector3d g = (p_m - map_->origin()) / res - Eigen::Vector3d::Constant(0.5);
  const Eigen::Vector3i base = g.array().floor().cast<int>();
  const Eigen::Vector3d f = g - base.cast<double>();
  double c[2][2][2];
  for (int z = 0; z < 2; ++z)
    for (int y = 0; y < 2; ++y)
      for (int x = 0; x < 2; ++x) c[x][y][z] = VoxelDistance(base + Eigen::Vector3i(x, y, z));
  const double c00 = c[0][0][0] * (1 - f.x()) + c[1][0][0] * f.x();
  const double c10 = c[0][1][0] * (1 - f.x()) + c[1][1][0] * f.x();
  const double c01 = c[0][0][1] * (1 - f.x()) + c[1][0][1] * f.x();
  const double c11 = c[0][1][1] * (1 - f.x()) + c[1][1][1] * f.x();
  const double c0 = c00 * (1 - f.y()) + c10 * f.y();
  const double c1 = c01 * (1 - f.y()) + c11 * f.y();
  if (gradient) {
    const double gz = (c1 - c0) / res;
    const double gy = ((c10 - c00) * (1 - f.z()) + (c11 - c01) * f.z()) / res;
    double gx = 0;
    for (int z = 0; z < 2; ++z)
      for (int y = 0; y < 2; ++y)
        gx += (c[1][y][z] - c[0][y][z]) * (y ? f.y() : 1 - f.y()) * (z ? f.z() : 1 - f.z());
    *gradient = Eigen::Vector3d(gx / res, gy, gz);
  }
  return c0 * (1 - f.z()) + c1 * f.z();
}

}  // namespace predrecon
