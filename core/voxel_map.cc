#include "core/voxel_map.h"

#include <algorithm>
#include <cstring>
#include <array>
#include <cmath>

#include <Eigen/Eigenvalues>

#include "absl/container/flat_hash_map.h"
#include "absl/strings/str_cat.h"
#include "core/status_macros.h"

namespace predrecon {
namespace {

constexpr int64_t kMaxBlockSlots = int64_t{1} << 24;

float Logit(double p) { return static_cast<float>(std::log(p / (1.0 - p))); }

absl::Status CheckProbability(double p, const char* field) {
  if (!(p > 0.0 && p < 1.0)) return absl::InvalidArgumentError(absl::StrCat(field, ": must be in (0, 1), got ", p));
  return absl::OkStatus();
}

}  // namespace

struct VoxelMap::Views {
  uint16_t count = 0;
  std::vector<std::array<float, 3>> cameras_m;  // the distinct viewpoints kept
};

struct ViewTable {
  absl::flat_hash_map<int64_t, VoxelMap::Views> by_voxel;
};

absl::Status VoxelMapOptions::Validate() const {
  if (!(resolution_m > 0.0) || !std::isfinite(resolution_m)) {
    return absl::InvalidArgumentError(absl::StrCat("resolution_m: must be > 0, got ", resolution_m));
  }
  if (!bounds_m.min().allFinite() || !bounds_m.max().allFinite() ||
      (bounds_m.min().array() >= bounds_m.max().array()).any()) {
    return absl::InvalidArgumentError("bounds_m: must be finite with min < max on every axis");
  }
  const int b = block_size_vox;
  if (b < 4 || b > 32 || (b & (b - 1)) != 0) {
    return absl::InvalidArgumentError(absl::StrCat("block_size_vox: must be a power of two in [4, 32], got ", b));
  }
  RETURN_IF_ERROR(CheckProbability(p_hit, "p_hit"));
  RETURN_IF_ERROR(CheckProbability(p_miss, "p_miss"));
  RETURN_IF_ERROR(CheckProbability(p_clamp_min, "p_clamp_min"));
  RETURN_IF_ERROR(CheckProbability(p_clamp_max, "p_clamp_max"));
  RETURN_IF_ERROR(CheckProbability(p_occupied, "p_occupied"));
  if (p_hit <= 0.5) return absl::InvalidArgumentError("p_hit: must be > 0.5");
  if (p_miss >= 0.5) return absl::InvalidArgumentError("p_miss: must be < 0.5");
  if (!(p_clamp_min < p_occupied && p_occupied <= p_clamp_max)) {
    return absl::InvalidArgumentError("p_occupied: must lie in (p_clamp_min, p_clamp_max]");
  }
  if (!(distinct_view_distance_m >= 0) || !(distinct_view_angle_rad >= 0)) {
    return absl::InvalidArgumentError("distinct_view_distance_m, distinct_view_angle_rad: must be >= 0");
  }
  if (max_views_per_voxel < 1 || max_views_per_voxel > 1000) {
    return absl::InvalidArgumentError("max_views_per_voxel: must be in [1, 1000]");
  }
  return absl::OkStatus();
}

absl::StatusOr<VoxelMap> VoxelMap::Create(const VoxelMapOptions& options) {
  RETURN_IF_ERROR(options.Validate());
  VoxelMap map;
  map.options_ = options;
  map.origin_m_ = options.bounds_m.min();
  map.inv_resolution_ = 1.0 / options.resolution_m;
  const Eigen::Vector3d extent = options.bounds_m.sizes() * map.inv_resolution_;
  map.dims_vox_ = (extent.array() - 1e-9).ceil().cast<int>().max(1);
  map.block_shift_ = 0;
  while ((1 << map.block_shift_) < options.block_size_vox) ++map.block_shift_;
  map.block_dims_ = (map.dims_vox_.array() + options.block_size_vox - 1) / options.block_size_vox;
  const int64_t slots = int64_t{map.block_dims_.x()} * map.block_dims_.y() * map.block_dims_.z();
  if (slots > kMaxBlockSlots || (map.dims_vox_.array() > 4096).any()) {
    return absl::InvalidArgumentError(absl::StrCat("bounds_m: a map of ", map.dims_vox_.x(), " x ", map.dims_vox_.y(),
                                                   " x ", map.dims_vox_.z(), " voxels is too large"));
  }
  map.block_table_.assign(slots, -1);
  map.blocks_.reserve(slots);  // never reallocates: concurrent readers stay valid
  map.allocation_mu_ = std::make_unique<absl::Mutex>();
  map.l_hit_ = Logit(options.p_hit);
  map.l_miss_ = Logit(options.p_miss);
  map.l_min_ = Logit(options.p_clamp_min);
  map.l_max_ = Logit(options.p_clamp_max);
  map.l_occ_ = Logit(options.p_occupied) - 1e-5f;  // at or above the threshold
  map.views_ = std::make_unique<ViewTable>();
  return map;
}

VoxelMap::VoxelMap(VoxelMap&&) noexcept = default;
VoxelMap& VoxelMap::operator=(VoxelMap&&) noexcept = default;
VoxelMap::~VoxelMap() = default;

const VoxelMap::Block* VoxelMap::FindBlock(const Eigen::Vector3i& v) const {
  if (!InMap(v)) return nullptr;
  const int32_t index = block_table_[BlockSlot(v)];
  return index < 0 ? nullptr : blocks_[index].get();
}

VoxelMap::Block* VoxelMap::AllocateBlockLocked(int64_t slot) {
  const int n = options_.block_size_vox * options_.block_size_vox * options_.block_size_vox;
  auto block = std::make_unique<Block>();
  block->log_odds.assign(n, 0.0f);
  block->state.assign(n, static_cast<uint8_t>(VoxelState::kUnknown));
  block->stamp.assign(n, 0);
  block->hit.assign(n, 0);
  block->changed_at = change_clock_;
  Block* raw = block.get();
  const auto index = static_cast<int32_t>(blocks_.size());
  blocks_.push_back(std::move(block));
  block_slots_.push_back(slot);
  __atomic_store_n(&block_table_[slot], index, __ATOMIC_RELEASE);
  return raw;
}

VoxelMap::Block* VoxelMap::GetOrAllocateBlock(const Eigen::Vector3i& v) {
  const int64_t slot = BlockSlot(v);
  const int32_t index = block_table_[slot];
  return index >= 0 ? blocks_[index].get() : AllocateBlockLocked(slot);
}

VoxelMap::Block* VoxelMap::GetOrAllocateBlockConcurrent(int64_t slot) {
  int32_t index = __atomic_load_n(&block_table_[slot], __ATOMIC_ACQUIRE);
  if (index >= 0) return blocks_[index].get();
  absl::MutexLock lock(allocation_mu_.get());
  index = __atomic_load_n(&block_table_[slot], __ATOMIC_ACQUIRE);
  return index >= 0 ? blocks_[index].get() : AllocateBlockLocked(slot);
}

VoxelState VoxelMap::State(const Eigen::Vector3i& v) const {
  const Block* b = FindBlock(v);
  return b ? static_cast<VoxelState>(b->state[VoxelInBlock(v)]) : VoxelState::kUnknown;
}

float VoxelMap::LogOdds(const Eigen::Vector3i& v) const {
  const Block* b = FindBlock(v);
  if (!b) return 0.0f;
  const int i = VoxelInBlock(v);
  return b->state[i] == static_cast<uint8_t>(VoxelState::kUnknown) ? 0.0f : b->log_odds[i];
}

void VoxelMap::Update(const Eigen::Vector3i& v, bool hit, VoxelState* before, VoxelState* after) {
  ++mutations_;
  Block* b = GetOrAllocateBlock(v);
  const int i = VoxelInBlock(v);
  const auto old_state = static_cast<VoxelState>(b->state[i]);
  float l = old_state == VoxelState::kUnknown ? 0.0f : b->log_odds[i];
  l = std::clamp(l + (hit ? l_hit_ : l_miss_), l_min_, l_max_);
  b->log_odds[i] = l;
  if (hit) b->hit[i] = 1;
  const VoxelState new_state = l >= l_occ_ ? VoxelState::kOccupied : VoxelState::kFree;
  b->state[i] = static_cast<uint8_t>(new_state);
  if (old_state != new_state) {
    MarkChanged(b);
    if (new_state == VoxelState::kOccupied) ++occupied_count_;
    if (old_state == VoxelState::kOccupied) --occupied_count_;
  }
  *before = old_state;
  *after = new_state;
}

const VoxelMap::Views* VoxelMap::FindViews(const Eigen::Vector3i& v) const {
  auto it = views_->by_voxel.find(LinearIndex(v));
  return it == views_->by_voxel.end() ? nullptr : &it->second;
}

int VoxelMap::AddObservation(const Eigen::Vector3i& v, const Eigen::Vector3f& camera_m) {
  ++mutations_;
  Views& views = views_->by_voxel[LinearIndex(v)];
  const Eigen::Vector3f center = VoxelCenter(v).cast<float>();
  const Eigen::Vector3f dir = (camera_m - center).normalized();
  const float min_dist2 = static_cast<float>(options_.distinct_view_distance_m * options_.distinct_view_distance_m);
  const float max_cos = static_cast<float>(std::cos(options_.distinct_view_angle_rad));
  for (const auto& c : views.cameras_m) {
    const Eigen::Vector3f other(c[0], c[1], c[2]);
    const bool near = (other - camera_m).squaredNorm() < min_dist2;
    const bool similar = dir.dot((other - center).normalized()) > max_cos;
    if (near && similar) return views.count;  // the same viewpoint again
  }
  if (static_cast<int>(views.cameras_m.size()) < options_.max_views_per_voxel) {
    cameras_recorded_ = true;
    views.cameras_m.push_back({camera_m.x(), camera_m.y(), camera_m.z()});
    if (views.count < 65535) {
      ++views.count;
      if (InMap(v)) {
        const int32_t index = block_table_[BlockSlot(v)];
        if (index >= 0) MarkChanged(blocks_[index].get());
      }
    }
  }
  return views.count;
}

int VoxelMap::ObservationCount(const Eigen::Vector3i& v) const {
  if (!IsOccupied(v)) return 0;
  const Views* views = FindViews(v);
  return views ? views->count : 0;
}

Eigen::Vector3f VoxelMap::SurfaceNormal(const Eigen::Vector3i& v) const {
  if (!IsOccupied(v)) return Eigen::Vector3f::Zero();
  // Direction toward the cameras that saw the voxel, to orient the normal.
  Eigen::Vector3f toward_views = Eigen::Vector3f::Zero();
  const Eigen::Vector3f center = VoxelCenter(v).cast<float>();
  // (A map loaded from snapshots keeps counts, no cameras: nothing to look up.)
  if (const Views* views = cameras_recorded_ ? FindViews(v) : nullptr) {
    for (const auto& c : views->cameras_m) {
      toward_views += (Eigen::Vector3f(c[0], c[1], c[2]) - center).normalized();
    }
  }
  Eigen::Matrix3d cov = Eigen::Matrix3d::Zero();
  Eigen::Vector3d mean = Eigen::Vector3d::Zero();
  int n = 0;
  constexpr int kRadius = 2;
  Eigen::Vector3d sum = Eigen::Vector3d::Zero();
  Eigen::Matrix3d sum2 = Eigen::Matrix3d::Zero();
  StateReader state(*this);
  for (int dz = -kRadius; dz <= kRadius; ++dz) {
    for (int dy = -kRadius; dy <= kRadius; ++dy) {
      for (int dx = -kRadius; dx <= kRadius; ++dx) {
        const Eigen::Vector3i u = v + Eigen::Vector3i(dx, dy, dz);
        if (state(u) != VoxelState::kOccupied) continue;
        const Eigen::Vector3d d(dx, dy, dz);
        sum += d;
        sum2 += d * d.transpose();
        ++n;
      }
    }
  }
  Eigen::Vector3f normal = Eigen::Vector3f::Zero();
  if (n >= 4) {
    mean = sum / n;
    cov = sum2 / n - mean * mean.transpose();
    Eigen::SelfAdjointEigenSolver<Eigen::Matrix3d> eig(cov);
    normal = eig.eigenvectors().col(0).cast<float>();  // smallest eigenvalue
    // Free space beside the voxel tells the outside when no camera is recorded.
    if (toward_views.squaredNorm() < 1e-12f) {
      for (int s : {1, -1}) {
        const Eigen::Vector3i probe = v + (normal * 1.5f * s).array().round().cast<int>().matrix();
        if (State(probe) == VoxelState::kFree) {
          toward_views = normal * s;
          break;
        }
      }
    }
    if (normal.dot(toward_views) < 0) normal = -normal;
  } else if (toward_views.squaredNorm() > 1e-12f) {
    normal = toward_views.normalized();
  }
  return normal;
}

std::vector<Eigen::Vector3i> VoxelMap::VoxelsInState(VoxelState state) const {
  std::vector<Eigen::Vector3i> out;
  if (state == VoxelState::kOccupied) out.reserve(occupied_count_);
  ForEachVoxelInState(state, [&out](const Eigen::Vector3i& v) { out.push_back(v); });
  return out;
}

void VoxelMap::ForEachBlock(absl::FunctionRef<bool(const Eigen::Vector3i&)> take_block,
                            absl::FunctionRef<void(const Eigen::Vector3i&, const Block&)> fn) const {
  std::vector<int32_t> order(blocks_.size());
  for (std::size_t i = 0; i < order.size(); ++i) order[i] = static_cast<int32_t>(i);
  std::sort(order.begin(), order.end(), [&](int32_t a, int32_t b) { return block_slots_[a] < block_slots_[b]; });
  for (int32_t index : order) {
    const int64_t slot = block_slots_[index];
    const Eigen::Vector3i block_index(static_cast<int>(slot % block_dims_.x()),
                                      static_cast<int>((slot / block_dims_.x()) % block_dims_.y()),
                                      static_cast<int>(slot / (int64_t{block_dims_.x()} * block_dims_.y())));
    if (take_block(block_index)) fn(block_index * options_.block_size_vox, *blocks_[index]);
  }
}

void VoxelMap::ForEachVoxelInState(VoxelState state, absl::FunctionRef<void(const Eigen::Vector3i&)> fn) const {
  const int b = options_.block_size_vox, s = block_shift_, m = b - 1;
  ForEachBlock([](const Eigen::Vector3i&) { return true; }, [&](const Eigen::Vector3i& base, const Block& block) {
    for (int i = 0; i < b * b * b; ++i) {
      if (block.state[i] != static_cast<uint8_t>(state)) continue;
      const Eigen::Vector3i v = base + Eigen::Vector3i(i & m, (i >> s) & m, i >> (2 * s));
      if (InMap(v)) fn(v);
    }
  });
}

void VoxelMap::ForEachFrontierVoxel(absl::FunctionRef<void(const Eigen::Vector3i&, const Eigen::Vector3i&)> fn,
                                    absl::FunctionRef<bool(const Eigen::Vector3i&)> take_block) const {
  const int b = options_.block_size_vox, s = block_shift_, m = b - 1;
  const auto kFree = static_cast<uint8_t>(VoxelState::kFree), kUnknown = static_cast<uint8_t>(VoxelState::kUnknown);
  // Strides of one step along x, y, z inside a block.
  const int stride[3] = {1, 1 << s, 1 << (2 * s)};
  const auto has_unknown = [&](const Block& k) {
    return std::memchr(k.state.data(), kUnknown, k.state.size()) != nullptr;
  };
  ForEachBlock(take_block, [&](const Eigen::Vector3i& base, const Block& block) {
    // The six neighbour blocks, looked up once: [axis][0] below, [axis][1]
    // above. A step out of a map voxel through a face stays in the map
    // exactly when the neighbour block's base does (bases are multiples of b).
    bool in_map[3][2];
    const Block* neighbour[3][2];
    bool unknown_across[3][2];  // the face can lead into unknown space
    bool any_across = false;
    for (int a = 0; a < 3; ++a)
      for (int d = 0; d < 2; ++d) {
        const Eigen::Vector3i n = base + Eigen::Vector3i::Unit(a) * (d == 0 ? -b : b);
        in_map[a][d] = InMap(n);  // outside the map is not unknown here
        neighbour[a][d] = in_map[a][d] ? FindBlock(n) : nullptr;
        unknown_across[a][d] = in_map[a][d] && (neighbour[a][d] == nullptr || has_unknown(*neighbour[a][d]));
        any_across = any_across || unknown_across[a][d];
      }
    // A block without unknown voxels, among neighbour blocks without any
    // either, holds no frontier (most free space, away from what is unseen);
    // in one without, only the voxels on a face toward unknown can be.
    const bool own_unknown = has_unknown(block);
    if (!own_unknown && !any_across) return;
    // A block wholly inside the map needs no bounds checks inside it.
    const bool whole = ((base.array() + b) <= dims_vox_.array()).all();
    for (int i = 0; i < b * b * b; ++i) {
      if (block.state[i] != kFree) continue;
      const int local[3] = {i & m, (i >> s) & m, i >> (2 * s)};
      if (!own_unknown) {
        bool on_face = false;
        for (int a = 0; a < 3 && !on_face; ++a)
          on_face = (local[a] == 0 && unknown_across[a][0]) || (local[a] == m && unknown_across[a][1]);
        if (!on_face) continue;
      }
      const Eigen::Vector3i v = base + Eigen::Vector3i(local[0], local[1], local[2]);
      if (!whole && !InMap(v)) continue;
      Eigen::Vector3i into_unknown = Eigen::Vector3i::Zero();
      for (int a = 0; a < 3; ++a)
        for (int d = 0; d < 2; ++d) {
          const int step = d == 0 ? -1 : 1;
          const int l = local[a] + step;
          bool unknown;
          if (l >= 0 && l < b) {
            // A neighbour inside the block is read from its state array.
            unknown = block.state[i + step * stride[a]] == kUnknown &&
                      (whole || InMap(Eigen::Vector3i(v + Eigen::Vector3i::Unit(a) * step)));
          } else if (!in_map[a][d]) {
            unknown = false;
          } else if (neighbour[a][d] == nullptr) {
            unknown = true;  // an unallocated block is unknown
          } else {
            int wrapped[3] = {local[0], local[1], local[2]};
            wrapped[a] = l < 0 ? m : 0;
            unknown = neighbour[a][d]->state[wrapped[0] | (wrapped[1] << s) | (wrapped[2] << (2 * s))] == kUnknown;
          }
          if (unknown) into_unknown[a] += step;
        }
      if (into_unknown != Eigen::Vector3i::Zero()) fn(v, into_unknown);
    }
  });
}

PointCloud3f VoxelMap::SurfacePoints(bool with_normals) const {
  PointCloud3f cloud;
  const auto voxels = OccupiedVoxels();
  cloud.points_m.reserve(voxels.size());
  for (const auto& v : voxels) cloud.points_m.push_back(VoxelCenter(v).cast<float>());
  if (with_normals) {
    cloud.normals.reserve(voxels.size());
    for (const auto& v : voxels) cloud.normals.push_back(SurfaceNormal(v));
  }
  return cloud;
}

SnapshotContent VoxelMap::ToSnapshotContent() const {
  return SnapshotContentOf([](const Block&) { return true; });
}

SnapshotContent VoxelMap::ChangedBlocksContent(uint64_t mark, uint64_t* next_mark) {
  SnapshotContent c = SnapshotContentOf(
      [mark](const Block& block) { return __atomic_load_n(&block.changed_at, __ATOMIC_RELAXED) > mark; });
  *next_mark = change_clock_++;
  return c;
}

SnapshotContent VoxelMap::SnapshotContentOf(absl::FunctionRef<bool(const Block&)> take) const {
  SnapshotContent c;
  c.geometry.origin_m = origin_m_;
  c.geometry.resolution_m = options_.resolution_m;
  c.geometry.dims_vox = dims_vox_;
  c.geometry.block_size_vox = options_.block_size_vox;
  c.map_version = version_;
  c.distinct_view_distance_m = options_.distinct_view_distance_m;
  c.distinct_view_angle_rad = options_.distinct_view_angle_rad;
  std::vector<int32_t> order;
  order.reserve(blocks_.size());
  for (std::size_t i = 0; i < blocks_.size(); ++i) {
    if (take(*blocks_[i])) order.push_back(static_cast<int32_t>(i));
  }
  std::sort(order.begin(), order.end(), [&](int32_t a, int32_t b) { return block_slots_[a] < block_slots_[b]; });
  const int b = options_.block_size_vox, s = block_shift_, m = b - 1;
  c.blocks.reserve(order.size());
  for (int32_t index : order) {
    const int64_t slot = block_slots_[index];
    SnapshotBlock out;
    out.index = {static_cast<int>(slot % block_dims_.x()), static_cast<int>((slot / block_dims_.x()) % block_dims_.y()),
                 static_cast<int>(slot / (int64_t{block_dims_.x()} * block_dims_.y()))};
    const Block& block = *blocks_[index];
    out.states = block.state;
    for (int i = 0; i < b * b * b; ++i) {
      if (block.state[i] != static_cast<uint8_t>(VoxelState::kOccupied)) continue;
      const Eigen::Vector3i v = out.index * b + Eigen::Vector3i(i & m, (i >> s) & m, i >> (2 * s));
      const Views* views = FindViews(v);
      out.observations.push_back(views ? views->count : 0);
    }
    c.blocks.push_back(std::move(out));
  }
  return c;
}

absl::StatusOr<VoxelMap> VoxelMap::FromSnapshotContent(const SnapshotContent& content, VoxelMapOptions options) {
  const SnapshotGeometry& g = content.geometry;
  if (content.base) return absl::InvalidArgumentError("map: a delta (base set), not a whole map");
  options.resolution_m = g.resolution_m;
  options.block_size_vox = g.block_size_vox;
  options.bounds_m = Bounds3d(g.origin_m, g.origin_m + g.dims_vox.cast<double>() * g.resolution_m);
  if (content.distinct_view_distance_m > 0) options.distinct_view_distance_m = content.distinct_view_distance_m;
  if (content.distinct_view_angle_rad > 0) options.distinct_view_angle_rad = content.distinct_view_angle_rad;
  ASSIGN_OR_RETURN(VoxelMap map, Create(options));
  if (map.dims_vox_ != g.dims_vox) {
    return absl::InvalidArgumentError("map: snapshot grid does not match its bounds");
  }
  map.LoadSnapshotBlocks(content, /*incremental=*/false);
  map.version_ = content.map_version;
  return map;
}

bool VoxelMap::ApplySnapshotDelta(const SnapshotContent& delta) {
  const SnapshotGeometry& g = delta.geometry;
  if (!delta.base || delta.base->map_version != version_ || loaded_at_ != mutations_ ||
      g.block_size_vox != options_.block_size_vox || g.dims_vox != dims_vox_ || g.resolution_m != options_.resolution_m ||
      g.origin_m != origin_m_) {
    return false;
  }
  TakeDistinctViewThresholds(delta);
  LoadSnapshotBlocks(delta, /*incremental=*/true);
  return true;
}

bool VoxelMap::ReloadSnapshotContent(const SnapshotContent& content) {
  const SnapshotGeometry& g = content.geometry;
  if (content.base) return false;
  if (g.block_size_vox != options_.block_size_vox || g.dims_vox != dims_vox_ || g.resolution_m != options_.resolution_m ||
      g.origin_m != origin_m_) {
    return false;
  }
  std::size_t held = 0;
  for (const SnapshotBlock& in : content.blocks) held += block_table_[BlockSlot(in.index * g.block_size_vox)] >= 0;
  if (held != blocks_.size()) return false;
  TakeDistinctViewThresholds(content);
  LoadSnapshotBlocks(content, /*incremental=*/loaded_at_ == mutations_);
  return true;
}

void VoxelMap::TakeDistinctViewThresholds(const SnapshotContent& content) {
  const VoxelMapOptions defaults;
  options_.distinct_view_distance_m =
      content.distinct_view_distance_m > 0 ? content.distinct_view_distance_m : defaults.distinct_view_distance_m;
  options_.distinct_view_angle_rad =
      content.distinct_view_angle_rad > 0 ? content.distinct_view_angle_rad : defaults.distinct_view_angle_rad;
}

void VoxelMap::LoadSnapshotBlocks(const SnapshotContent& content, bool incremental) {
  if (!incremental) {
    views_->by_voxel.clear();
    cameras_recorded_ = false;
    occupied_count_ = 0;
  }
  stamp_ = 0;
  const int b = options_.block_size_vox, s = block_shift_, m = b - 1, n = b * b * b;
  const auto kOccupied = static_cast<uint8_t>(VoxelState::kOccupied);
  for (const SnapshotBlock& in : content.blocks) {
    const Eigen::Vector3i base = in.index * b;
    Block* block = GetOrAllocateBlock(base);
    const auto index = static_cast<std::size_t>(block_table_[BlockSlot(base)]);
    if (loaded_counts_.size() <= index) loaded_counts_.resize(index + 1);
    std::vector<uint16_t>& counts = loaded_counts_[index];
    // Unchanged since the last load (states and counts): nothing to write.
    if (incremental && counts == in.observations &&
        std::memcmp(block->state.data(), in.states.data(), static_cast<std::size_t>(n)) == 0) {
      continue;
    }
    // (A block a load wrote, or a new one, has stamps 0 already.)
    if (!incremental) std::fill(block->stamp.begin(), block->stamp.end(), 0u);
    MarkChanged(block);
    std::size_t next_count = 0;
    for (int i = 0; i < n; ++i) {
      const uint8_t before = block->state[i];
      const auto st = static_cast<VoxelState>(in.states[i]);
      block->state[i] = in.states[i];
      block->log_odds[i] = st == VoxelState::kFree ? l_min_ : st == VoxelState::kOccupied ? l_occ_ + 1e-5f : 0.0f;
      block->hit[i] = st == VoxelState::kOccupied;
      const bool was = incremental && before == kOccupied;
      occupied_count_ += (st == VoxelState::kOccupied) - static_cast<int>(was);
      const uint16_t count = st == VoxelState::kOccupied ? in.observations[next_count++] : 0;
      if (count == 0 && !was) continue;
      const Eigen::Vector3i v = base + Eigen::Vector3i(i & m, (i >> s) & m, i >> (2 * s));
      if (count > 0) {
        views_->by_voxel[LinearIndex(v)].count = count;
      } else {
        views_->by_voxel.erase(LinearIndex(v));
      }
    }
    counts = in.observations;
  }
  version_ = content.map_version;
  loaded_at_ = mutations_;
}

}  // namespace predrecon
