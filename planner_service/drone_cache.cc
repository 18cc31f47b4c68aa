#include "planner_service/drone_cache.h"

#include <chrono>
#include <cstring>

#include "absl/strings/str_cat.h"

namespace predrecon::planner {
namespace {

using Clock = std::chrono::steady_clock;

double Ms(Clock::time_point a, Clock::time_point b) { return std::chrono::duration<double, std::milli>(b - a).count(); }

bool SameOptions(const InternalSpaceOptions& a, const InternalSpaceOptions& b) {
  return a.cell_m == b.cell_m && a.max_points == b.max_points && a.ring_views == b.ring_views &&
         a.view_from_above == b.view_from_above && a.view_distance == b.view_distance && a.image_px == b.image_px &&
         a.clearance_m == b.clearance_m && a.ghpr.gamma == b.ghpr.gamma;
}

// Appends the occupied voxels of `block` (linear index `at`) to `out`; none
// for a block without surface (one count per occupied voxel: blocks of free
// space only are skipped unread).
void AppendOccupied(const SnapshotBlock& block, int64_t at, int per_block, OccupiedVoxels* out) {
  if (block.observations.empty()) return;
  for (int i = 0; i < per_block; ++i)
    if (block.states[i] == static_cast<uint8_t>(VoxelStateCode::kOccupied)) out->offsets.push_back(static_cast<uint16_t>(i));
  out->counts.insert(out->counts.end(), block.observations.begin(), block.observations.end());
  out->blocks.push_back(at);
  out->begin.push_back(static_cast<uint32_t>(out->offsets.size()));
}

}  // namespace

OccupiedVoxels OccupiedVoxelsOf(const SnapshotContent& content) {
  OccupiedVoxels out;
  const SnapshotGeometry& g = content.geometry;
  out.begin.push_back(0);
  for (const SnapshotBlock& block : content.blocks) AppendOccupied(block, g.BlockLinearIndex(block.index), g.VoxelsPerBlock(), &out);
  return out;
}

OccupiedVoxels OccupiedVoxelsWithDelta(const OccupiedVoxels& before, const SnapshotContent& delta) {
  OccupiedVoxels out;
  const SnapshotGeometry& g = delta.geometry;
  const int per_block = g.VoxelsPerBlock();
  out.begin.push_back(0);
  std::size_t i = 0;
  auto copy_before = [&](std::size_t k) {
    out.offsets.insert(out.offsets.end(), before.offsets.begin() + before.begin[k],
                       before.offsets.begin() + before.begin[k + 1]);
    out.counts.insert(out.counts.end(), before.counts.begin() + before.begin[k], before.counts.begin() + before.begin[k + 1]);
    out.blocks.push_back(before.blocks[k]);
    out.begin.push_back(static_cast<uint32_t>(out.offsets.size()));
  };
  for (const SnapshotBlock& block : delta.blocks) {
    const int64_t at = g.BlockLinearIndex(block.index);
    for (; i < before.blocks.size() && before.blocks[i] < at; ++i) copy_before(i);
    if (i < before.blocks.size() && before.blocks[i] == at) ++i;  // replaced by the delta's
    AppendOccupied(block, at, per_block, &out);
  }
  for (; i < before.blocks.size(); ++i) copy_before(i);
  return out;
}

namespace {

// Voxel indices of OccupiedVoxels entries (block linear index, offset in block).
class OccupiedVoxelIndex {
 public:
  explicit OccupiedVoxelIndex(const SnapshotGeometry& geometry)
      : block_dims_(geometry.BlockDims()), b_(geometry.block_size_vox) {
    while ((1 << shift_) < b_) ++shift_;
  }
  Eigen::Vector3i operator()(int64_t block, uint16_t offset) const {
    const int m = b_ - 1;
    const Eigen::Vector3i index(static_cast<int>(block % block_dims_.x()),
                                static_cast<int>(block / block_dims_.x() % block_dims_.y()),
                                static_cast<int>(block / (int64_t{block_dims_.x()} * block_dims_.y())));
    return index * b_ + Eigen::Vector3i(offset & m, (offset >> shift_) & m, offset >> (2 * shift_));
  }

 private:
  Eigen::Vector3i block_dims_;
  int b_;
  int shift_ = 0;
};

}  // namespace

std::vector<Eigen::Vector3i> ListOccupied(const OccupiedVoxels& occupied, const SnapshotGeometry& geometry) {
  const OccupiedVoxelIndex voxel(geometry);
  std::vector<Eigen::Vector3i> out;
  out.reserve(occupied.offsets.size());
  for (std::size_t k = 0; k < occupied.blocks.size(); ++k)
    for (uint32_t j = occupied.begin[k]; j < occupied.begin[k + 1]; ++j)
      out.push_back(voxel(occupied.blocks[k], occupied.offsets[j]));
  return out;
}

void DiffOccupied(const OccupiedVoxels& before, const OccupiedVoxels& after, const SnapshotGeometry& geometry,
                  std::vector<Eigen::Vector3i>* newly_occupied, std::vector<Eigen::Vector3i>* newly_freed) {
  const OccupiedVoxelIndex voxel(geometry);
  auto all = [&](const OccupiedVoxels& o, std::size_t k, std::vector<Eigen::Vector3i>* out) {
    for (uint32_t j = o.begin[k]; j < o.begin[k + 1]; ++j) out->push_back(voxel(o.blocks[k], o.offsets[j]));
  };
  std::size_t i = 0, j = 0;
  while (i < before.blocks.size() || j < after.blocks.size()) {
    if (j == after.blocks.size() || (i < before.blocks.size() && before.blocks[i] < after.blocks[j])) {
      all(before, i++, newly_freed);
      continue;
    }
    if (i == before.blocks.size() || after.blocks[j] < before.blocks[i]) {
      all(after, j++, newly_occupied);
      continue;
    }
    // The same block in both: merge the sorted offsets (most blocks are unchanged).
    const uint16_t* a = before.offsets.data() + before.begin[i];
    const uint16_t* a_end = before.offsets.data() + before.begin[i + 1];
    const uint16_t* c = after.offsets.data() + after.begin[j];
    const uint16_t* c_end = after.offsets.data() + after.begin[j + 1];
    const int64_t block = after.blocks[j];
    if (a_end - a == c_end - c && std::memcmp(a, c, sizeof(uint16_t) * (a_end - a)) == 0) {
      ++i, ++j;
      continue;
    }
    while (a != a_end || c != c_end) {
      if (c == c_end || (a != a_end && *a < *c)) {
        newly_freed->push_back(voxel(block, *a++));
      } else if (a == a_end || *c < *a) {
        newly_occupied->push_back(voxel(block, *c++));
      } else {
        ++a, ++c;
      }
    }
    ++i, ++j;
  }
}

void DroneMapState::FinishEsdf() {
  if (!esdf_pending_) return;
  esdf_pending_ = false;
  if (esdf_rebuild_) {
    esdf_->Rebuild();
  } else {
    esdf_->Update(pending_occupied_, pending_freed_);
  }
  pending_occupied_.clear();
  pending_freed_.clear();
}

void DroneMapState::UpdateEsdf(std::vector<Eigen::Vector3i> newly_occupied, std::vector<Eigen::Vector3i> newly_freed,
                               bool rebuild, bool defer) {
  pending_occupied_ = std::move(newly_occupied);
  pending_freed_ = std::move(newly_freed);
  esdf_rebuild_ = rebuild;
  esdf_pending_ = true;
  if (!defer) FinishEsdf();
}

absl::Status DroneMapState::Sync(const SnapshotContent& content, uint32_t crc32, const EsdfOptions& esdf_options,
                                 MapSyncStats* stats, bool defer_esdf) {
  FinishEsdf();  // the last sync's, if it was deferred and never finished
  MapSyncStats local;
  MapSyncStats& s = stats != nullptr ? *stats : local;
  s = MapSyncStats();
  const bool compatible = map_ != nullptr && esdf_ != nullptr && geometry_ == content.geometry &&
                          esdf_max_distance_m_ == esdf_options.max_distance_m;
  if (compatible && crc32 != 0 && crc32 == crc32_ && content.map_version == map_version_) {
    s.kind = MapSyncStats::Kind::kReused;
    return absl::OkStatus();
  }
  auto t = Clock::now();
  if (content.base) {
    // A delta: on the map it is based on, or not at all (the client sends the whole map then).
    const bool at_base = compatible && SnapshotKey{map_version_, crc32_} == *content.base;
    if (!at_base || !map_->ApplySnapshotDelta(content)) {
      return absl::FailedPreconditionError(absl::StrCat(
          "map.base: this planner holds no map of the drone at map_version ", content.base->map_version,
          " with payload CRC ", content.base->payload_crc32,
          " (a restarted planner, another replica or an evicted cache): send the whole snapshot"));
    }
    s.decode_ms = Ms(t, Clock::now());
    t = Clock::now();
    OccupiedVoxels occupied = OccupiedVoxelsWithDelta(occupied_, content);
    std::vector<Eigen::Vector3i> newly_occupied, newly_freed;
    DiffOccupied(occupied_, occupied, content.geometry, &newly_occupied, &newly_freed);
    s.diff_ms = Ms(t, Clock::now());
    t = Clock::now();
    s.kind = MapSyncStats::Kind::kUpdated;
    s.newly_occupied = static_cast<int64_t>(newly_occupied.size());
    s.newly_freed = static_cast<int64_t>(newly_freed.size());
    UpdateEsdf(std::move(newly_occupied), std::move(newly_freed), /*rebuild=*/false, defer_esdf);
    s.esdf_ms = Ms(t, Clock::now());
    occupied_ = std::move(occupied);
    occupied_list_ = ListOccupied(occupied_, content.geometry);
    map_version_ = content.map_version;
    crc32_ = crc32;
    return absl::OkStatus();
  }
  // The new map in place of the old one where it can be (the ESDF keeps
  // pointing at *map_), else built afresh.
  const bool reloaded = compatible && map_->ReloadSnapshotContent(content);
  absl::StatusOr<VoxelMap> fresh = absl::UnknownError("unused");
  if (!reloaded) {
    fresh = VoxelMap::FromSnapshotContent(content);
    if (!fresh.ok()) {
      map_.reset();
      esdf_.reset();
      return fresh.status();
    }
  }
  s.decode_ms = Ms(t, Clock::now());
  t = Clock::now();
  OccupiedVoxels occupied = OccupiedVoxelsOf(content);
  if (compatible) {
    std::vector<Eigen::Vector3i> newly_occupied, newly_freed;
    DiffOccupied(occupied_, occupied, content.geometry, &newly_occupied, &newly_freed);
    s.diff_ms = Ms(t, Clock::now());
    t = Clock::now();
    if (!reloaded) *map_ = *std::move(fresh);  // the ESDF keeps pointing at *map_, now the new map
    s.kind = MapSyncStats::Kind::kUpdated;
    s.newly_occupied = static_cast<int64_t>(newly_occupied.size());
    s.newly_freed = static_cast<int64_t>(newly_freed.size());
    UpdateEsdf(std::move(newly_occupied), std::move(newly_freed), /*rebuild=*/false, defer_esdf);
  } else {
    s.diff_ms = Ms(t, Clock::now());
    t = Clock::now();
    map_ = std::make_unique<VoxelMap>(*std::move(fresh));
    auto esdf = Esdf::Create(map_.get(), esdf_options);
    if (!esdf.ok()) {
      map_.reset();
      esdf_.reset();
      return esdf.status();
    }
    esdf_ = *std::move(esdf);
    UpdateEsdf({}, {}, /*rebuild=*/true, defer_esdf);
    s.kind = MapSyncStats::Kind::kBuilt;
    s.newly_occupied = map_->occupied_count();
  }
  s.esdf_ms = Ms(t, Clock::now());
  occupied_ = std::move(occupied);
  occupied_list_ = ListOccupied(occupied_, content.geometry);
  geometry_ = content.geometry;
  esdf_max_distance_m_ = esdf_options.max_distance_m;
  map_version_ = content.map_version;
  crc32_ = crc32;
  return absl::OkStatus();
}

const InternalSpace* DroneMapState::FindInternalSpace(const std::vector<Eigen::Vector3f>& surface_m,
                                                      const InternalSpaceOptions& options) const {
  if (!has_internal_ || !SameOptions(options, internal_options_) || surface_m.size() != internal_surface_.size()) {
    return nullptr;
  }
  if (!surface_m.empty() &&
      std::memcmp(surface_m.data(), internal_surface_.data(), sizeof(Eigen::Vector3f) * surface_m.size()) != 0) {
    return nullptr;
  }
  return &internal_;
}

void DroneMapState::SetInternalSpace(std::vector<Eigen::Vector3f> surface_m, const InternalSpaceOptions& options,
                                     InternalSpace space) {
  has_internal_ = true;
  internal_surface_ = std::move(surface_m);
  internal_options_ = options;
  internal_ = std::move(space);
}

std::unique_ptr<DroneMapState> DroneCache::Take(const std::string& drone_id) {
  absl::MutexLock lock(&mu_);
  auto it = entries_.find(drone_id);
  if (it == entries_.end()) return nullptr;
  std::unique_ptr<DroneMapState> state = std::move(it->second.state);
  order_.erase(it->second.place);
  entries_.erase(it);
  return state;
}

void DroneCache::Put(const std::string& drone_id, std::unique_ptr<DroneMapState> state) {
  if (capacity_ <= 0 || state == nullptr || !state->has_map()) return;
  std::unique_ptr<DroneMapState> evicted;  // destroyed outside the lock
  absl::MutexLock lock(&mu_);
  auto it = entries_.find(drone_id);
  if (it != entries_.end()) {
    evicted = std::move(it->second.state);
    order_.erase(it->second.place);
    entries_.erase(it);
  }
  order_.push_front(drone_id);
  entries_[drone_id] = Entry{std::move(state), order_.begin()};
  if (static_cast<int>(entries_.size()) > capacity_) {
    auto last = entries_.find(order_.back());
    evicted = std::move(last->second.state);
    entries_.erase(last);
    order_.pop_back();
  }
}

int DroneCache::size() const {
  absl::MutexLock lock(&mu_);
  return static_cast<int>(entries_.size());
}

}  // namespace predrecon::planner
