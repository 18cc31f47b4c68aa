#include "core/snapshot_codec.h"

#include <zlib.h>

#if defined(__SSE2__) && defined(__GNUC__)
#include <emmintrin.h>
#endif

#include <algorithm>
#include <cmath>
#include <cstring>
#include <limits>

#include "absl/strings/str_cat.h"
#include "core/geometry.h"
#include "core/status_macros.h"

namespace predrecon {
namespace {

constexpr uint32_t kFormatVersion = 1;
constexpr int kMaxDimVox = 4096;
// Coarsest voxel a map may have.
constexpr double kMaxResolution_m = 10.0;
constexpr int64_t kMaxVoxels = int64_t{1} << 31;
constexpr uint32_t kMaxRawPayloadBytes = 1u << 30;

// Appends varints to a string, growing it ahead of the writes: Reserve(k)
// before writing at most k bytes.
class VarintWriter {
 public:
  explicit VarintWriter(std::size_t expected) { out_.resize(std::max<std::size_t>(expected, 64)); }
  void Reserve(std::size_t bytes) {
    if (out_.size() - size_ < bytes) out_.resize(std::max(2 * out_.size(), size_ + bytes));
  }
  void Put(uint64_t v) {
    char* p = out_.data() + size_;
    while (v >= 0x80) {
      *p++ = static_cast<char>((v & 0x7f) | 0x80);
      v >>= 7;
    }
    *p++ = static_cast<char>(v);
    size_ = static_cast<std::size_t>(p - out_.data());
  }
  std::size_t size() const { return size_; }
  std::string Finish() {
    out_.resize(size_);
    return std::move(out_);
  }

 private:
  std::string out_;
  std::size_t size_ = 0;
};

// Bytes of the longest varint of a run word (run <= 32^3, << 2) and of a count.
constexpr std::size_t kMaxRunVarint = 3;
constexpr std::size_t kMaxCountVarint = 3;

// The end of the run of bytes equal to states[v] that starts at v (< n).
inline int RunEnd(const uint8_t* states, int v, int n) {
  const uint8_t s = states[v];
  int end = v + 1;
#if defined(__SSE2__) && defined(__GNUC__)
  // Sixteen states at a time: the first differing byte is the lowest clear
  // bit of the equality mask.
  const __m128i broadcast = _mm_set1_epi8(static_cast<char>(s));
  for (; end + 16 <= n; end += 16) {
    const __m128i chunk = _mm_loadu_si128(reinterpret_cast<const __m128i*>(states + end));
    const unsigned equal = static_cast<unsigned>(_mm_movemask_epi8(_mm_cmpeq_epi8(chunk, broadcast)));
    if (equal != 0xffffu) return end + __builtin_ctz(~equal);
  }
#endif
#if defined(__BYTE_ORDER__) && __BYTE_ORDER__ == __ORDER_LITTLE_ENDIAN__
  // Eight states at a time: the first differing byte is the lowest set byte
  // of the difference.
  const uint64_t pattern = 0x0101010101010101ull * s;
  for (; end + 8 <= n; end += 8) {
    uint64_t word;
    std::memcpy(&word, states + end, 8);
    const uint64_t diff = word ^ pattern;
    if (diff != 0) return end + (__builtin_ctzll(diff) >> 3);
  }
#endif
  while (end < n && states[end] == s) ++end;
  return end;
}

// Reads varints from a byte range; every failure is sticky and reported once.
class VarintReader {
 public:
  VarintReader(const std::string& data) : p_(data.data()), end_(data.data() + data.size()) {}
  bool Next(uint64_t* v) {
    if (p_ < end_ && (static_cast<uint8_t>(*p_) & 0x80) == 0) {  // one byte, the common case
      *v = static_cast<uint8_t>(*p_++);
      return true;
    }
    uint64_t result = 0;
    for (int shift = 0; shift < 64 && p_ < end_; shift += 7) {
      const auto byte = static_cast<uint8_t>(*p_++);
      result |= static_cast<uint64_t>(byte & 0x7f) << shift;
      if ((byte & 0x80) == 0) {
        *v = result;
        return true;
      }
    }
    return false;
  }
  bool AtEnd() const { return p_ == end_; }

 private:
  const char* p_;
  const char* end_;
};

absl::Status Invalid(const std::string& field, const std::string& what) {
  return absl::InvalidArgumentError(absl::StrCat(field, ": ", what));
}

absl::Status ValidateGeometry(const SnapshotGeometry& g, const std::string& field) {
  if (!g.origin_m.allFinite()) return Invalid(field + ".origin_m", "must be finite");
  if (!std::isfinite(g.resolution_m) || g.resolution_m <= 0.0 || g.resolution_m > kMaxResolution_m) {
    return Invalid(field + ".resolution_m",
                   absl::StrCat("must be a finite value in (0, ", kMaxResolution_m, "] m, got ", g.resolution_m));
  }
  if (g.origin_m.cwiseAbs().maxCoeff() > kWorldLimit_m) {
    return Invalid(field + ".origin_m", absl::StrCat("is outside the world limit of +-", kWorldLimit_m, " m"));
  }
  const char* axes[] = {"dim_x_vox", "dim_y_vox", "dim_z_vox"};
  for (int a = 0; a < 3; ++a) {
    if (g.dims_vox[a] < 1 || g.dims_vox[a] > kMaxDimVox) {
      return Invalid(absl::StrCat(field, ".", axes[a]),
                     absl::StrCat("must be in [1, ", kMaxDimVox, "], got ", g.dims_vox[a]));
    }
  }
  const Eigen::Vector3d far_corner = g.origin_m + g.dims_vox.cast<double>() * g.resolution_m;
  if (far_corner.cwiseAbs().maxCoeff() > kWorldLimit_m) {
    return Invalid(field, absl::StrCat("the grid reaches beyond the world limit of +-", kWorldLimit_m, " m"));
  }
  const int64_t voxels = int64_t{g.dims_vox.x()} * g.dims_vox.y() * g.dims_vox.z();
  if (voxels > kMaxVoxels) {
    return Invalid(field, absl::StrCat("grid of ", voxels, " voxels exceeds the limit of ", kMaxVoxels));
  }
  const int b = g.block_size_vox;
  if (b < 4 || b > 32 || (b & (b - 1)) != 0) {
    return Invalid(field + ".block_size_vox", absl::StrCat("must be a power of two in [4, 32], got ", b));
  }
  return absl::OkStatus();
}

// True when voxel v of the block lies inside the grid.
inline bool InGrid(const SnapshotGeometry& g, const Eigen::Vector3i& block, int v) {
  const int b = g.block_size_vox;
  const int x = block.x() * b + v % b;
  const int y = block.y() * b + (v / b) % b;
  const int z = block.z() * b + v / (b * b);
  return x < g.dims_vox.x() && y < g.dims_vox.y() && z < g.dims_vox.z();
}

// True when every voxel of the block lies inside the grid.
inline bool BlockInsideGrid(const SnapshotGeometry& g, const Eigen::Vector3i& block) {
  return ((block.array() + 1) * g.block_size_vox <= g.dims_vox.array()).all();
}

// True when voxels [v, v + run) of the block all lie inside the grid.
inline bool RunInGrid(const SnapshotGeometry& g, const Eigen::Vector3i& block, int v, int run) {
  if (BlockInsideGrid(g, block)) return true;
  for (int k = v; k < v + run; ++k) {
    if (!InGrid(g, block, k)) return false;
  }
  return true;
}

// Block coordinates from a linear block index; nb: g.BlockDims().
Eigen::Vector3i BlockFromLinear(const Eigen::Vector3i& nb, int64_t linear) {
  return {static_cast<int>(linear % nb.x()), static_cast<int>((linear / nb.x()) % nb.y()),
          static_cast<int>(linear / (int64_t{nb.x()} * nb.y()))};
}

}  // namespace

Eigen::Vector3i SnapshotGeometry::BlockDims() const {
  return (dims_vox.array() + block_size_vox - 1) / block_size_vox;
}

int64_t SnapshotGeometry::BlockLinearIndex(const Eigen::Vector3i& block) const {
  const Eigen::Vector3i nb = BlockDims();
  return block.x() + int64_t{nb.x()} * (block.y() + int64_t{nb.y()} * block.z());
}

absl::Status SnapshotCodecOptions::Validate() const {
  if (compression_level < 1 || compression_level > 9) {
    return absl::InvalidArgumentError(
        absl::StrCat("compression_level: must be in [1, 9], got ", compression_level));
  }
  return absl::OkStatus();
}

absl::StatusOr<v1::VoxelMapSnapshot> EncodeSnapshot(const SnapshotContent& content,
                                                    const SnapshotCodecOptions& options) {
  RETURN_IF_ERROR(options.Validate());
  const SnapshotGeometry& g = content.geometry;
  RETURN_IF_ERROR(ValidateGeometry(g, "content.geometry"));
  const Eigen::Vector3i nb = g.BlockDims();
  const int n = g.VoxelsPerBlock();

  // Most blocks are a few runs: about 8 bytes each, plus the counts.
  VarintWriter raw(16 + content.blocks.size() * 16);
  raw.Reserve(10 + 10 * content.blocks.size());
  raw.Put(content.blocks.size());
  int64_t previous = -1;
  for (std::size_t i = 0; i < content.blocks.size(); ++i) {
    const SnapshotBlock& block = content.blocks[i];
    if ((block.index.array() < 0).any() || (block.index.array() >= nb.array()).any()) {
      return absl::InvalidArgumentError(absl::StrCat("content.blocks[", i, "].index: outside the grid"));
    }
    const int64_t linear = g.BlockLinearIndex(block.index);
    if (linear <= previous) {
      return absl::InvalidArgumentError(
          absl::StrCat("content.blocks[", i, "]: blocks must be in ascending linear index, each once"));
    }
    raw.Put(static_cast<uint64_t>(linear - previous - 1));
    previous = linear;
  }

  uint64_t occupied_total = 0;
  for (std::size_t i = 0; i < content.blocks.size(); ++i) {
    const SnapshotBlock& block = content.blocks[i];
    if (static_cast<int>(block.states.size()) != n) {
      return absl::InvalidArgumentError(absl::StrCat("content.blocks[", i, "].states: ", block.states.size(),
                                                     " states, expected ", n));
    }
    const uint8_t* states = block.states.data();
    const bool inside = BlockInsideGrid(g, block.index);
    raw.Reserve(kMaxRunVarint * static_cast<std::size_t>(n));  // at most n runs
    std::size_t occupied = 0;
    int v = 0;
    while (v < n) {
      const uint8_t s = states[v];
      if (s > static_cast<uint8_t>(VoxelStateCode::kOccupied)) {
        return absl::InvalidArgumentError(
            absl::StrCat("content.blocks[", i, "].states[", v, "]: unknown state ", int{s}));
      }
      const int run = RunEnd(states, v, n) - v;
      if (s != static_cast<uint8_t>(VoxelStateCode::kUnknown) && !inside && !RunInGrid(g, block.index, v, run)) {
        return absl::InvalidArgumentError(
            absl::StrCat("content.blocks[", i, "].states[", v, "..]: known voxel outside the grid"));
      }
      if (s == static_cast<uint8_t>(VoxelStateCode::kOccupied)) occupied += run;
      raw.Put((static_cast<uint64_t>(run) << 2) | s);
      v += run;
    }
    if (block.observations.size() != occupied) {
      return absl::InvalidArgumentError(absl::StrCat("content.blocks[", i, "].observations: ",
                                                     block.observations.size(), " counts for ", occupied,
                                                     " occupied voxels"));
    }
    occupied_total += occupied;
  }
  for (const SnapshotBlock& block : content.blocks) {
    raw.Reserve(kMaxCountVarint * block.observations.size());
    for (uint16_t c : block.observations) raw.Put(c);
  }
  if (raw.size() > kMaxRawPayloadBytes) {
    return absl::ResourceExhaustedError(absl::StrCat("snapshot payload of ", raw.size(), " bytes exceeds ",
                                                     kMaxRawPayloadBytes));
  }
  const std::string raw_bytes = raw.Finish();

  uLongf packed_size = compressBound(raw_bytes.size());
  std::string packed(packed_size, '\0');
  const int rc = compress2(reinterpret_cast<Bytef*>(packed.data()), &packed_size,
                           reinterpret_cast<const Bytef*>(raw_bytes.data()), raw_bytes.size(), options.compression_level);
  if (rc != Z_OK) return absl::InternalError(absl::StrCat("zlib compress2 failed with code ", rc));
  packed.resize(packed_size);

  v1::VoxelMapSnapshot out;
  out.set_format_version(kFormatVersion);
  out.set_map_version(content.map_version);
  out.mutable_origin_m()->set_x(g.origin_m.x());
  out.mutable_origin_m()->set_y(g.origin_m.y());
  out.mutable_origin_m()->set_z(g.origin_m.z());
  out.set_resolution_m(g.resolution_m);
  out.set_dim_x_vox(g.dims_vox.x());
  out.set_dim_y_vox(g.dims_vox.y());
  out.set_dim_z_vox(g.dims_vox.z());
  out.set_block_size_vox(g.block_size_vox);
  out.set_encoding(v1::SNAPSHOT_ENCODING_BLOCK_RLE_DEFLATE);
  out.set_payload_crc32(crc32(0L, reinterpret_cast<const Bytef*>(packed.data()), packed.size()));
  out.set_payload(std::move(packed));
  out.set_block_count(content.blocks.size());
  out.set_occupied_count(occupied_total);
  out.set_raw_payload_bytes(raw_bytes.size());
  out.set_distinct_view_distance_m(content.distinct_view_distance_m);
  out.set_distinct_view_angle_rad(content.distinct_view_angle_rad);
  if (content.base) {
    out.mutable_base()->set_map_version(content.base->map_version);
    out.mutable_base()->set_payload_crc32(content.base->payload_crc32);
  }
  return out;
}

SnapshotKey KeyOf(const v1::VoxelMapSnapshot& snapshot) {
  return SnapshotKey{snapshot.map_version(), snapshot.payload_crc32()};
}

absl::Status ApplySnapshotDelta(const SnapshotContent& delta, SnapshotContent* map) {
  if (!delta.base) return absl::InvalidArgumentError("delta: has no base (a whole map, not a delta)");
  if (map->base) return absl::InvalidArgumentError("map: is itself a delta, not a whole map");
  const SnapshotGeometry& a = delta.geometry;
  const SnapshotGeometry& b = map->geometry;
  if (!(a == b)) return absl::InvalidArgumentError("delta: its grid differs from its base's");
  if (delta.base->map_version != map->map_version) {
    return absl::InvalidArgumentError(absl::StrCat("delta: based on map_version ", delta.base->map_version,
                                                   ", the map is at ", map->map_version));
  }
  std::vector<SnapshotBlock> merged;
  merged.reserve(map->blocks.size() + delta.blocks.size());
  auto old_it = map->blocks.begin();
  for (const SnapshotBlock& changed : delta.blocks) {
    const int64_t at = a.BlockLinearIndex(changed.index);
    for (; old_it != map->blocks.end() && b.BlockLinearIndex(old_it->index) < at; ++old_it) {
      merged.push_back(std::move(*old_it));
    }
    if (old_it != map->blocks.end() && b.BlockLinearIndex(old_it->index) == at) ++old_it;
    merged.push_back(changed);
  }
  for (; old_it != map->blocks.end(); ++old_it) merged.push_back(std::move(*old_it));
  map->blocks = std::move(merged);
  map->map_version = delta.map_version;
  map->distinct_view_distance_m = delta.distinct_view_distance_m;
  map->distinct_view_angle_rad = delta.distinct_view_angle_rad;
  return absl::OkStatus();
}

absl::StatusOr<SnapshotContent> SnapshotChain::Resolve(const v1::VoxelMapSnapshot& snapshot, bool answered,
                                                       const std::string& field) {
  ASSIGN_OR_RETURN(SnapshotContent content, DecodeSnapshot(snapshot, field));
  if (content.base) {
    auto it = std::find_if(kept_.begin(), kept_.end(), [&](const auto& k) { return k.first == *content.base; });
    if (it == kept_.end()) {
      return absl::FailedPreconditionError(absl::StrCat(field, ".base: no earlier snapshot at map_version ",
                                                        content.base->map_version, " with payload CRC ",
                                                        content.base->payload_crc32));
    }
    SnapshotContent whole = it->second;
    RETURN_IF_ERROR(ApplySnapshotDelta(content, &whole));
    content = std::move(whole);
  }
  if (!answered) return content;
  kept_.emplace_back(KeyOf(snapshot), content);
  while (static_cast<int>(kept_.size()) > keep_) kept_.pop_front();
  return content;
}

absl::Status ValidateSnapshotHeader(const v1::VoxelMapSnapshot& s, const std::string& field) {
  if (s.format_version() != kFormatVersion) {
    return Invalid(field + ".format_version",
                   absl::StrCat("unsupported version ", s.format_version(), " (this build reads ", kFormatVersion, ")"));
  }
  if (s.encoding() != v1::SNAPSHOT_ENCODING_BLOCK_RLE_DEFLATE) {
    return Invalid(field + ".encoding", absl::StrCat("unknown or unspecified encoding ", s.encoding()));
  }
  SnapshotGeometry g;
  g.origin_m = {s.origin_m().x(), s.origin_m().y(), s.origin_m().z()};
  g.resolution_m = s.resolution_m();
  const auto clamp_dim = [](uint32_t d) { return static_cast<int>(std::min<uint32_t>(d, kMaxDimVox + 1)); };
  g.dims_vox = {clamp_dim(s.dim_x_vox()), clamp_dim(s.dim_y_vox()), clamp_dim(s.dim_z_vox())};
  g.block_size_vox = static_cast<int>(std::min<uint32_t>(s.block_size_vox(), 1024));
  if (s.dim_x_vox() > kMaxDimVox || s.dim_y_vox() > kMaxDimVox || s.dim_z_vox() > kMaxDimVox) {
    const char* axis = s.dim_x_vox() > kMaxDimVox ? "dim_x_vox" : s.dim_y_vox() > kMaxDimVox ? "dim_y_vox" : "dim_z_vox";
    return Invalid(absl::StrCat(field, ".", axis), absl::StrCat("must be in [1, ", kMaxDimVox, "]"));
  }
  RETURN_IF_ERROR(ValidateGeometry(g, field));
  const Eigen::Vector3i nb = g.BlockDims();
  const uint64_t max_blocks = uint64_t(nb.x()) * nb.y() * nb.z();
  if (s.block_count() > max_blocks) {
    return Invalid(field + ".block_count", absl::StrCat(s.block_count(), " blocks in a grid of ", max_blocks));
  }
  if (s.occupied_count() > uint64_t(s.block_count()) * g.VoxelsPerBlock()) {
    return Invalid(field + ".occupied_count", "more occupied voxels than the blocks hold");
  }
  // Worst case: one 2-byte run per voxel, a 3-byte count per occupied voxel, 5 bytes per block index.
  const uint64_t raw_bound = 16 + uint64_t(s.block_count()) * (5 + 2 * g.VoxelsPerBlock()) +
                             3 * uint64_t(s.occupied_count());
  if (s.raw_payload_bytes() == 0 || s.raw_payload_bytes() > std::min<uint64_t>(raw_bound, kMaxRawPayloadBytes)) {
    return Invalid(field + ".raw_payload_bytes",
                   absl::StrCat(s.raw_payload_bytes(), " is inconsistent with ", s.block_count(), " blocks"));
  }
  if (s.payload().empty()) return Invalid(field + ".payload", "is empty");
  if (!std::isfinite(s.distinct_view_distance_m()) || s.distinct_view_distance_m() < 0) {
    return Invalid(field + ".distinct_view_distance_m", "must be finite and >= 0");
  }
  if (!std::isfinite(s.distinct_view_angle_rad()) || s.distinct_view_angle_rad() < 0) {
    return Invalid(field + ".distinct_view_angle_rad", "must be finite and >= 0");
  }
  return absl::OkStatus();
}

absl::StatusOr<SnapshotContent> DecodeSnapshot(const v1::VoxelMapSnapshot& s, const std::string& field) {
  RETURN_IF_ERROR(ValidateSnapshotHeader(s, field));
  const uint32_t crc = crc32(0L, reinterpret_cast<const Bytef*>(s.payload().data()), s.payload().size());
  if (crc != s.payload_crc32()) {
    return Invalid(field + ".payload", absl::StrCat("corrupted: CRC-32 is ", crc, ", header says ", s.payload_crc32()));
  }
  std::string raw(s.raw_payload_bytes(), '\0');
  uLongf raw_size = raw.size();
  const int rc = uncompress(reinterpret_cast<Bytef*>(raw.data()), &raw_size,
                            reinterpret_cast<const Bytef*>(s.payload().data()), s.payload().size());
  if (rc != Z_OK || raw_size != raw.size()) {
    return Invalid(field + ".payload", absl::StrCat("corrupted: does not inflate to raw_payload_bytes (zlib code ", rc, ")"));
  }

  SnapshotContent content;
  SnapshotGeometry& g = content.geometry;
  g.origin_m = {s.origin_m().x(), s.origin_m().y(), s.origin_m().z()};
  g.resolution_m = s.resolution_m();
  g.dims_vox = Eigen::Vector3i(s.dim_x_vox(), s.dim_y_vox(), s.dim_z_vox());
  g.block_size_vox = s.block_size_vox();
  content.map_version = s.map_version();
  content.distinct_view_distance_m = s.distinct_view_distance_m();
  content.distinct_view_angle_rad = s.distinct_view_angle_rad();
  if (s.has_base()) content.base = SnapshotKey{s.base().map_version(), s.base().payload_crc32()};

  const Eigen::Vector3i nb = g.BlockDims();
  const int64_t max_linear = int64_t{nb.x()} * nb.y() * nb.z();
  const int n = g.VoxelsPerBlock();
  const std::string payload_field = field + ".payload";
  VarintReader reader(raw);
  uint64_t count = 0;
  if (!reader.Next(&count) || count != s.block_count()) {
    return Invalid(payload_field, "corrupted: block count does not match block_count");
  }
  content.blocks.resize(count);
  int64_t previous = -1;
  for (SnapshotBlock& block : content.blocks) {
    uint64_t delta = 0;
    if (!reader.Next(&delta) || delta >= static_cast<uint64_t>(max_linear - previous - 1)) {
      return Invalid(payload_field, "corrupted: block index out of range");
    }
    previous += static_cast<int64_t>(delta) + 1;
    block.index = BlockFromLinear(nb, previous);
  }
  uint64_t occupied_total = 0;
  std::vector<uint32_t> occupied_per_block(count, 0);
  std::vector<uint8_t> states(static_cast<std::size_t>(n) + 16);  // one block's states, built in place
  for (std::size_t i = 0; i < count; ++i) {
    SnapshotBlock& block = content.blocks[i];
    const bool inside = BlockInsideGrid(g, block.index);
    int v = 0;
    while (v < n) {
      uint64_t word = 0;
      if (!reader.Next(&word)) return Invalid(payload_field, "corrupted: truncated voxel runs");
      const uint64_t run = word >> 2;
      const auto state = static_cast<uint8_t>(word & 3);
      if (state > static_cast<uint8_t>(VoxelStateCode::kOccupied)) {
        return Invalid(payload_field, "corrupted: unknown voxel state");
      }
      if (run == 0 || run > static_cast<uint64_t>(n - v)) {
        return Invalid(payload_field, "corrupted: voxel run overflows its block");
      }
      if (state != static_cast<uint8_t>(VoxelStateCode::kUnknown)) {
        if (!inside && !RunInGrid(g, block.index, v, static_cast<int>(run))) {
          return Invalid(payload_field, "corrupted: known voxel outside the grid");
        }
        if (state == static_cast<uint8_t>(VoxelStateCode::kOccupied)) occupied_per_block[i] += run;
      }
      uint8_t* out = states.data() + v;
      if (run <= 16) {  // the common short run: two 8-byte stores (the buffer has room past n)
        const uint64_t pattern = 0x0101010101010101ull * state;
        std::memcpy(out, &pattern, 8);
        std::memcpy(out + 8, &pattern, 8);
      } else {
        std::memset(out, state, run);
      }
      v += static_cast<int>(run);
    }
    block.states.assign(states.data(), states.data() + n);
    occupied_total += occupied_per_block[i];
  }
  if (occupied_total != s.occupied_count()) {
    return Invalid(payload_field, "corrupted: occupied voxels do not match occupied_count");
  }
  for (std::size_t i = 0; i < count; ++i) {
    SnapshotBlock& block = content.blocks[i];
    block.observations.resize(occupied_per_block[i]);
    for (uint16_t& c : block.observations) {
      uint64_t value = 0;
      if (!reader.Next(&value) || value > std::numeric_limits<uint16_t>::max()) {
        return Invalid(payload_field, "corrupted: bad observation count");
      }
      c = static_cast<uint16_t>(value);
    }
  }
  if (!reader.AtEnd()) return Invalid(payload_field, "corrupted: trailing bytes");
  return content;
}

std::vector<uint8_t> ToDenseStates(const SnapshotContent& content) {
  const SnapshotGeometry& g = content.geometry;
  const int64_t dx = g.dims_vox.x(), dy = g.dims_vox.y();
  std::vector<uint8_t> dense(static_cast<std::size_t>(dx * dy * g.dims_vox.z()), 0);
  const int b = g.block_size_vox;
  for (const SnapshotBlock& block : content.blocks) {
    for (int v = 0; v < g.VoxelsPerBlock(); ++v) {
      if (block.states[v] == 0 || !InGrid(g, block.index, v)) continue;
      const int64_t x = block.index.x() * b + v % b;
      const int64_t y = block.index.y() * b + (v / b) % b;
      const int64_t z = block.index.z() * b + v / (b * b);
      dense[x + dx * (y + dy * z)] = block.states[v];
    }
  }
  return dense;
}

}  // namespace predrecon
