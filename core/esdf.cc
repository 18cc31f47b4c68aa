#include "core/esdf.h"

#include <array>
#include <chrono>
#include <cmath>
#include <limits>
#include <type_traits>

// The wave compares rows of neighbours with SSE2 where it can; elsewhere, or
// with PREDRECON_ESDF_NO_SIMD (to compare the two), one at a time, with the
// same result.
#if defined(__SSE2__) && defined(__GNUC__) && !defined(PREDRECON_ESDF_NO_SIMD)
#include <emmintrin.h>
#define PREDRECON_ESDF_SSE2 1
#endif
#if defined(__GNUC__)
#define PREDRECON_ESDF_INLINE __attribute__((always_inline))
#else
#define PREDRECON_ESDF_INLINE
#endif

#include "absl/strings/str_cat.h"

namespace predrecon {
namespace {

constexpr uint32_t kNone = 0xffffffffu;
constexpr int32_t kFar = std::numeric_limits<int32_t>::max();
// Below this squared distance (2048 voxels), distinct integers have distinct
// float square roots, so comparing the integers is comparing the distances.
constexpr int32_t kExactSq = int32_t{1} << 22;
// The largest squared distance between two voxels of a map (4096^3 at most).
constexpr int32_t kMaxMapSq = 3 * 4096 * 4096;
// A squared offset standing for "outside the map": larger than any max_sq_,
// and three of them still fit an int32.
constexpr int32_t kOut = int32_t{1} << 29;
// dist_sq_ holds this many unused entries before voxel 0 and after the last
// voxel, so that a window of 4 around a row's neighbours can always be loaded.
constexpr std::size_t kPad = 4;
// At most this many voxels' arrays are reserved up front (about 21 bytes each:
// 700 MB of address space, no memory until used).
constexpr int64_t kReservedVoxels = int64_t{1} << 25;

// The distance as the FIESTA wave has always computed it: the float norm of
// the integer offset.
inline float DistVox(int32_t dist_sq) { return std::sqrt(static_cast<float>(dist_sq)); }

// Whether squared distance `a` is closer than `current` (kFar: none), as the
// float distances compare.
inline bool Closer(int32_t a, int32_t current) {
  return a < current && (a < kExactSq || current == kFar || DistVox(a) < DistVox(current));
}

}  // namespace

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
  // Voxel references cover every block slot (with the map's limits of 4096
  // voxels an axis and < 2^31 voxels this is < 2^32; checked all the same).
  const int b = map->block_size();
  if (int64_t(map->block_table_.size()) * b * b * b >= int64_t{kNone}) {
    return absl::InvalidArgumentError("map: too many voxels for the ESDF");
  }
  return std::unique_ptr<Esdf>(new Esdf(map, options));
}

Esdf::Esdf(const VoxelMap* map, EsdfOptions options)
    : map_(map), options_(options), max_vox_(static_cast<float>(options.max_distance_m / map->resolution())) {
  table_.assign(map->block_table_.size(), -1);
  dims_ = map->dims_vox();
  block_dims_ = map->block_dims_;
  shift_ = map->block_shift_;
  block_ = map->block_size();
  // The arrays grow with the blocks the wave reaches. Grown by doubling, each
  // growth copied the whole field into fresh pages (50-100 ms on a village
  // or palace map: the planner's slowest map syncs). Reserved for the whole
  // map up front they are never copied: a reservation is address space only,
  // its pages are touched as blocks are allocated (up to kReservedVoxels;
  // larger maps double past that).
  const auto reserved = static_cast<std::size_t>(
      std::min<int64_t>(static_cast<int64_t>(table_.size()) << (3 * shift_), kReservedVoxels));
  dist_sq_.reserve(kPad + reserved + kPad);
  links_.reserve(reserved);
  head_.reserve(reserved);
  settled_.reserve(reserved);
  // The largest squared distance whose float distance is within max_vox_
  // (DistVox is non-decreasing, so this is a threshold).
  const double guess = std::floor(std::min<double>(double{max_vox_} * max_vox_, kMaxMapSq));
  int64_t sq = static_cast<int64_t>(guess);
  while (sq > 0 && DistVox(static_cast<int32_t>(sq)) > max_vox_) --sq;
  while (sq < kMaxMapSq && DistVox(static_cast<int32_t>(sq + 1)) <= max_vox_) ++sq;
  max_sq_ = static_cast<int32_t>(sq);
}

Esdf::~Esdf() = default;

uint32_t Esdf::Ref(const Eigen::Vector3i& v) const {
  const int s = shift_, m = block_ - 1;
  const int64_t slot = (v.x() >> s) + int64_t{block_dims_.x()} * ((v.y() >> s) + int64_t{block_dims_.y()} * (v.z() >> s));
  const int32_t index = table_[slot];
  if (index < 0) return kNone;
  return (static_cast<uint32_t>(index) << (3 * s)) |
         static_cast<uint32_t>((v.x() & m) | ((v.y() & m) << s) | ((v.z() & m) << (2 * s)));
}

uint32_t Esdf::RefOrAllocate(const Eigen::Vector3i& v) {
  const int s = shift_, m = block_ - 1;
  const int64_t slot = (v.x() >> s) + int64_t{block_dims_.x()} * ((v.y() >> s) + int64_t{block_dims_.y()} * (v.z() >> s));
  int32_t index = table_[slot];
  if (index < 0) index = AllocateBlock(slot, v.x() & ~m, v.y() & ~m, v.z() & ~m);
  return (static_cast<uint32_t>(index) << (3 * s)) |
         static_cast<uint32_t>((v.x() & m) | ((v.y() & m) << s) | ((v.z() & m) << (2 * s)));
}

int32_t Esdf::AllocateBlock(int64_t slot, int x, int y, int z) {
  const auto index = static_cast<int32_t>(bases_.size());
  table_[slot] = index;
  bases_.push_back({x, y, z, static_cast<int32_t>(slot)});
  const std::size_t n = bases_.size() << (3 * shift_);
  dist_sq_.resize(kPad + n + kPad, kFar);
  links_.resize(n, Link{kNone, kNone, kNone});
  head_.resize(n, kNone);
  settled_.resize(n, 1);
  // Link the block with its allocated neighbours, both ways.
  std::array<int32_t, 27>& mine = neighbours_.emplace_back();
  const int b[3] = {x >> shift_, y >> shift_, z >> shift_};
  const int nb[3] = {block_dims_.x(), block_dims_.y(), block_dims_.z()};
  for (int k = 0; k < 27; ++k) {
    const int o[3] = {k % 3 - 1, (k / 3) % 3 - 1, k / 9 - 1};
    int32_t other = -1;
    if (b[0] + o[0] >= 0 && b[0] + o[0] < nb[0] && b[1] + o[1] >= 0 && b[1] + o[1] < nb[1] && b[2] + o[2] >= 0 &&
        b[2] + o[2] < nb[2]) {
      other = table_[slot + o[0] + int64_t{nb[0]} * (o[1] + int64_t{nb[1]} * o[2])];
    }
    mine[k] = other;
    if (other >= 0) neighbours_[other][26 - k] = index;
  }
  return index;
}

int32_t Esdf::AllocateNeighbour(int32_t block, int k) {
  const int o[3] = {k % 3 - 1, (k / 3) % 3 - 1, k / 9 - 1};
  const BlockBase base = bases_[block];
  const int64_t slot = base.slot + o[0] + int64_t{block_dims_.x()} * (o[1] + int64_t{block_dims_.y()} * o[2]);
  return AllocateBlock(slot, base.x + o[0] * block_, base.y + o[1] * block_, base.z + o[2] * block_);
}

Eigen::Vector3i Esdf::Coords(uint32_t ref) const {
  const int s = shift_;
  const uint32_t m = static_cast<uint32_t>(block_ - 1);
  const BlockBase& base = bases_[ref >> (3 * s)];
  return {base.x + static_cast<int>(ref & m), base.y + static_cast<int>((ref >> s) & m),
          base.z + static_cast<int>((ref >> (2 * s)) & m)};
}

void Esdf::SetClosest(uint32_t voxel, uint32_t obstacle, int32_t dist_sq) {
  Link* links = links_.data();
  Link& l = links[voxel];
  if (l.closest != obstacle) {
    if (l.closest != kNone) {  // unlink from the previous obstacle's list
      if (l.prev != kNone) {
        links[l.prev].next = l.next;
      } else {
        head_[l.closest] = l.next;
      }
      if (l.next != kNone) links[l.next].prev = l.prev;
    }
    uint32_t& head = head_[obstacle];
    l.closest = obstacle;
    l.prev = kNone;
    l.next = head;
    if (head != kNone) links[head].prev = voxel;
    head = voxel;
  }
  dist_sq_[kPad + voxel] = dist_sq;
}

// The 26 neighbours as X(ix, iy, iz), each index 0..2 for a step of -1..+1,
// in the wave's order: z outermost, x innermost.
#define PREDRECON_ESDF_NEIGHBOURS(X)                                                                    \
  X(0, 0, 0) X(1, 0, 0) X(2, 0, 0) X(0, 1, 0) X(1, 1, 0) X(2, 1, 0) X(0, 2, 0) X(1, 2, 0) X(2, 2, 0)   \
  X(0, 0, 1) X(1, 0, 1) X(2, 0, 1) X(0, 1, 1)            X(2, 1, 1) X(0, 2, 1) X(1, 2, 1) X(2, 2, 1)   \
  X(0, 0, 2) X(1, 0, 2) X(2, 0, 2) X(0, 1, 2) X(1, 1, 2) X(2, 1, 2) X(0, 2, 2) X(1, 2, 2) X(2, 2, 2)

int64_t Esdf::Propagate() { return max_sq_ < kExactSq ? PropagateImpl<false>() : PropagateImpl<true>(); }

// The wave: pops a voxel, offers its closest obstacle to its 26 neighbours
// in the order above, and queues those it brings closer. With kFloatTies
// (max_sq_ of 2048 voxels or more), equal float distances of distinct
// squared distances count as equal, as they always have.
template <bool kFloatTies>
int64_t Esdf::PropagateImpl() {
  int64_t changed = 0;
  const int s = shift_, s2 = 2 * shift_, s3 = 3 * shift_;
  const int m = block_ - 1;
  const int32_t max_sq = max_sq_;
  const int dims[3] = {dims_.x(), dims_.y(), dims_.z()};
  const int unit[3] = {1, 1 << s, 1 << s2};
  // Views of the arrays, renewed whenever a block is allocated.
  int32_t* dist = nullptr;
  Link* links = nullptr;
  uint32_t* heads = nullptr;
  uint8_t* settled = nullptr;
  auto views = [&]() {
    dist = dist_sq_.data() + kPad;
    links = links_.data();
    heads = head_.data();
    settled = settled_.data();
  };
  views();
  // Makes obstacle c, at squared distance d, voxel n's closest (SetClosest).
  auto accept = [&](uint32_t n, uint32_t c, int32_t d) PREDRECON_ESDF_INLINE {
    Link& l = links[n];
    if (l.closest != c) {
      if (l.closest != kNone) {
        if (l.prev != kNone) {
          links[l.prev].next = l.next;
        } else {
          heads[l.closest] = l.next;
        }
        if (l.next != kNone) links[l.next].prev = l.prev;
      }
      const uint32_t h = heads[c];
      l.closest = c;
      l.prev = kNone;
      l.next = h;
      if (h != kNone) links[h].prev = n;
      heads[c] = n;
    }
    dist[n] = d;
    settled[n] = 0;
    queue_.push_back(n);
    ++changed;
  };
  auto offer = [&](uint32_t n, uint32_t c, int32_t d) PREDRECON_ESDF_INLINE {
    const int32_t current = dist[n];
    if (d < current && (!kFloatTies || d < kExactSq || current == kFar || DistVox(d) < DistVox(current))) {
      accept(n, c, d);
    }
  };
  while (queue_head_ < queue_.size()) {
    if (queue_head_ >= 65536 && 2 * queue_head_ >= queue_.size()) {
      // Drop the popped part, so that the queue holds about the wave front.
      queue_.erase(queue_.begin(), queue_.begin() + static_cast<std::ptrdiff_t>(queue_head_));
      queue_head_ = 0;
    }
    const uint32_t v = queue_[queue_head_++];
    // Popped again with the closest obstacle it was last popped with: its
    // neighbours are no farther than that obstacle already (distances only
    // fall during the wave), so offering it again would change nothing.
    if (settled[v]) continue;
    settled[v] = 1;
    const uint32_t c = links[v].closest;
    if (c == kNone) continue;
    const uint32_t vblock = v >> s3;
    const BlockBase vb = bases_[vblock];
    const int l[3] = {static_cast<int>(v & m), static_cast<int>((v >> s) & m), static_cast<int>((v >> s2) & m)};
    const int p[3] = {vb.x + l[0], vb.y + l[1], vb.z + l[2]};
    const BlockBase cb = bases_[c >> s3];
    // Offset from the obstacle to the voxel, per axis.
    const int e[3] = {p[0] - (cb.x + static_cast<int>(c & m)), p[1] - (cb.y + static_cast<int>((c >> s) & m)),
                      p[2] - (cb.z + static_cast<int>((c >> s2) & m))};
    // Squared offsets of the neighbours per axis and step (kOut: out of the map).
    int32_t q[3][3];
    for (int a = 0; a < 3; ++a) {
      q[a][0] = p[a] > 0 ? (e[a] - 1) * (e[a] - 1) : kOut;
      q[a][1] = e[a] * e[a];
      q[a][2] = p[a] + 1 < dims[a] ? (e[a] + 1) * (e[a] + 1) : kOut;
    }
    const bool inside_y = l[1] > 0 && l[1] < m, inside_z = l[2] > 0 && l[2] < m;
    // Per axis and step: the neighbouring block (its part of the index into
    // neighbours_) and the place in it; for voxels on a block face.
    int key[3][3];
    uint32_t part[3][3];
    auto face_tables = [&]() {
      for (int a = 0; a < 3; ++a) {
        const int scale = a == 0 ? 1 : a == 1 ? 3 : 9;
        key[a][0] = l[a] == 0 ? 0 : scale;
        key[a][1] = scale;
        key[a][2] = l[a] == m ? 2 * scale : scale;
        part[a][0] = static_cast<uint32_t>(((l[a] - 1) & m) * unit[a]);
        part[a][1] = static_cast<uint32_t>(l[a] * unit[a]);
        part[a][2] = static_cast<uint32_t>(((l[a] + 1) & m) * unit[a]);
      }
    };
    // The neighbour block `k`, allocated on first use, as a reference base.
    const int32_t* around = neighbours_[vblock].data();
    auto block = [&](int k) PREDRECON_ESDF_INLINE {
      int32_t nb = around[k];
      if (nb < 0) {
        nb = AllocateNeighbour(static_cast<int32_t>(vblock), k);
        views();
        around = neighbours_[vblock].data();
      }
      return static_cast<uint32_t>(nb) << s3;
    };
#if defined(PREDRECON_ESDF_SSE2)
    if (!kFloatTies) {
      // The neighbours of the 9 rows along x are compared 4 lanes at a time,
      // from a window of dist around the pop's x: lane i holds x + wo + i.
      // A neighbour across a block face in x (the pop at x = 0 or m of its
      // block) is offered on its own, before (x - 1) or after (x + 1) the
      // lanes, keeping the order. kX: the pop at x = 0 (0), inside (1) or at
      // x = m (2) of its block; kOwn: all 9 rows in the pop's block.
      const int32_t q0 = q[0][0], q1 = q[0][1], q2 = q[0][2];
      const int32_t qx_min = std::min(std::min(q0, q1), q2);
      const int32_t qx_centre_min = std::min(q0, q2);
      const uint32_t lx = static_cast<uint32_t>(l[0]);
      const uint32_t yz_mask = ((uint32_t{1} << s3) - 1) & ~static_cast<uint32_t>(m);
      auto rows = [&](auto x_case, auto own) PREDRECON_ESDF_INLINE {
        constexpr int kX = decltype(x_case)::value;
        constexpr bool kOwn = decltype(own)::value;
        constexpr int wo = kX == 0 ? -1 : -2;
        const __m128i limit = _mm_set1_epi32(max_sq + 1);
        const __m128i qx = kX == 0   ? _mm_set_epi32(kOut, q2, q1, kOut)
                           : kX == 1 ? _mm_set_epi32(q2, q1, q0, kOut)
                                     : _mm_set_epi32(kOut, q1, q0, kOut);
        const __m128i qx_centre = kX == 0   ? _mm_set_epi32(kOut, q2, kOut, kOut)
                                  : kX == 1 ? _mm_set_epi32(q2, kOut, q0, kOut)
                                            : _mm_set_epi32(kOut, kOut, q0, kOut);
        auto row = [&](auto iy_c, auto iz_c) PREDRECON_ESDF_INLINE {
          constexpr int iy = decltype(iy_c)::value, iz = decltype(iz_c)::value;
          constexpr bool kCentre = iy == 1 && iz == 1;
          const int32_t qyz = q[1][iy] + q[2][iz];
          if (qyz + (kCentre ? qx_centre_min : qx_min) > max_sq) return;
          uint32_t r;
          int yz_key;
          if constexpr (kOwn) {
            r = v + (iy - 1) * unit[1] + (iz - 1) * unit[2];
            yz_key = 12;
          } else {
            yz_key = key[1][iy] + key[2][iz];
            r = block(1 + yz_key) | part[1][iy] | part[2][iz] | lx;
          }
          if constexpr (kX == 0) {
            if (q0 + qyz <= max_sq) offer(block(yz_key) | (r & yz_mask) | static_cast<uint32_t>(m), c, q0 + qyz);
          }
          const __m128i d = _mm_add_epi32(kCentre ? qx_centre : qx, _mm_set1_epi32(qyz));
          const __m128i current = _mm_loadu_si128(reinterpret_cast<const __m128i*>(dist + r + wo));
          int bits =
              _mm_movemask_ps(_mm_castsi128_ps(_mm_and_si128(_mm_cmplt_epi32(d, limit), _mm_cmplt_epi32(d, current))));
          if (bits != 0) {
            alignas(16) int32_t dd[4];
            _mm_store_si128(reinterpret_cast<__m128i*>(dd), d);
            do {
              const int lane = __builtin_ctz(static_cast<unsigned>(bits));
              accept(r + wo + lane, c, dd[lane]);
              bits &= bits - 1;
            } while (bits != 0);
          }
          if constexpr (kX == 2) {
            if (q2 + qyz <= max_sq) offer(block(2 + yz_key) | (r & yz_mask), c, q2 + qyz);
          }
        };
        using I0 = std::integral_constant<int, 0>;
        using I1 = std::integral_constant<int, 1>;
        using I2 = std::integral_constant<int, 2>;
        row(I0{}, I0{});
        row(I1{}, I0{});
        row(I2{}, I0{});
        row(I0{}, I1{});
        row(I1{}, I1{});
        row(I2{}, I1{});
        row(I0{}, I2{});
        row(I1{}, I2{});
        row(I2{}, I2{});
      };
      using Left = std::integral_constant<int, 0>;
      using Middle = std::integral_constant<int, 1>;
      using Right = std::integral_constant<int, 2>;
      if (inside_y && inside_z) {
        using Own = std::true_type;
        if (lx == 0) {
          rows(Left{}, Own{});
        } else if (lx == static_cast<uint32_t>(m)) {
          rows(Right{}, Own{});
        } else {
          rows(Middle{}, Own{});
        }
      } else {
        face_tables();
        using Other = std::false_type;
        if (lx == 0) {
          rows(Left{}, Other{});
        } else if (lx == static_cast<uint32_t>(m)) {
          rows(Right{}, Other{});
        } else {
          rows(Middle{}, Other{});
        }
      }
      continue;
    }
#endif
    if (l[0] > 0 && l[0] < m && inside_y && inside_z) {
      // Every neighbour is in this block.
      const int ry[3] = {-unit[1], 0, unit[1]}, rz[3] = {-unit[2], 0, unit[2]};
#define PREDRECON_ESDF_INSIDE(ix, iy, iz)                           \
  {                                                                 \
    const int32_t d = q[0][ix] + q[1][iy] + q[2][iz];               \
    if (d <= max_sq) offer(v + ((ix) - 1) + ry[iy] + rz[iz], c, d); \
  }
      PREDRECON_ESDF_NEIGHBOURS(PREDRECON_ESDF_INSIDE)
#undef PREDRECON_ESDF_INSIDE
      continue;
    }
    face_tables();
#define PREDRECON_ESDF_FACE(ix, iy, iz)                                                                   \
  {                                                                                                       \
    const int32_t d = q[0][ix] + q[1][iy] + q[2][iz];                                                     \
    if (d <= max_sq) {                                                                                    \
      const uint32_t nb = block(key[0][ix] + key[1][iy] + key[2][iz]);                                    \
      offer(nb | (part[0][ix] + part[1][iy] + part[2][iz]), c, d);                                        \
    }                                                                                                     \
  }
    PREDRECON_ESDF_NEIGHBOURS(PREDRECON_ESDF_FACE)
#undef PREDRECON_ESDF_FACE
  }
  queue_.clear();
  queue_head_ = 0;
  return changed;
}

#undef PREDRECON_ESDF_NEIGHBOURS

EsdfUpdateStats Esdf::Update(const std::vector<Eigen::Vector3i>& newly_occupied,
                             const std::vector<Eigen::Vector3i>& newly_freed) {
  const auto t0 = std::chrono::steady_clock::now();
  EsdfUpdateStats stats;
  // Removed obstacles: clear every voxel whose closest obstacle they were.
  std::vector<uint32_t> cleared;
  for (const Eigen::Vector3i& o : newly_freed) {
    if (!map_->InMap(o) || map_->IsOccupied(o)) continue;
    const uint32_t ol = Ref(o);
    if (ol == kNone) continue;
    uint32_t n = head_[ol];
    while (n != kNone) {
      Link& l = links_[n];
      const uint32_t next = l.next;
      l = Link{kNone, kNone, kNone};
      dist_sq_[kPad + n] = kFar;
      cleared.push_back(n);
      n = next;
    }
    head_[ol] = kNone;
    ++stats.removed;
  }
  // Re-seed the cleared voxels from neighbours that still have an obstacle.
  const int s = shift_, m = block_ - 1;
  const int unit[3] = {1, 1 << s, 1 << (2 * s)};
  const int dims[3] = {dims_.x(), dims_.y(), dims_.z()};
  for (uint32_t v : cleared) {
    const uint32_t vblock = v >> (3 * s);
    const BlockBase vb = bases_[vblock];
    const int l[3] = {static_cast<int>(v & m), static_cast<int>((v >> s) & m), static_cast<int>((v >> (2 * s)) & m)};
    const int p[3] = {vb.x + l[0], vb.y + l[1], vb.z + l[2]};
    // Per axis and step: in the map, the neighbouring block's part of the
    // neighbours_ index, the place in it.
    bool ok[3][3];
    int key[3][3];
    uint32_t part[3][3];
    for (int a = 0; a < 3; ++a) {
      const int scale = a == 0 ? 1 : a == 1 ? 3 : 9;
      for (int d = 0; d < 3; ++d) {
        const int ld = l[a] + d - 1;
        ok[a][d] = p[a] + d - 1 >= 0 && p[a] + d - 1 < dims[a];
        key[a][d] = (ld < 0 ? 0 : ld > m ? 2 : 1) * scale;
        part[a][d] = static_cast<uint32_t>((ld & m) * unit[a]);
      }
    }
    const std::array<int32_t, 27>& around = neighbours_[vblock];
    int32_t best = kFar;
    uint32_t best_obstacle = kNone;
    for (int iz = 0; iz < 3; ++iz) {
      for (int iy = 0; iy < 3; ++iy) {
        for (int ix = 0; ix < 3; ++ix) {
          if (!(ok[0][ix] && ok[1][iy] && ok[2][iz])) continue;
          const int32_t nb = around[key[0][ix] + key[1][iy] + key[2][iz]];
          if (nb < 0) continue;
          const uint32_t n = (static_cast<uint32_t>(nb) << (3 * s)) | part[0][ix] | part[1][iy] | part[2][iz];
          const uint32_t c = links_[n].closest;
          if (c == kNone) continue;
          const BlockBase cb = bases_[c >> (3 * s)];
          const int ex = p[0] - (cb.x + static_cast<int>(c & m));
          const int ey = p[1] - (cb.y + static_cast<int>((c >> s) & m));
          const int ez = p[2] - (cb.z + static_cast<int>((c >> (2 * s)) & m));
          const int32_t d = ex * ex + ey * ey + ez * ez;
          if (Closer(d, best)) {
            best = d;
            best_obstacle = c;
          }
        }
      }
    }
    if (best_obstacle != kNone && best <= max_sq_) {
      SetClosest(v, best_obstacle, best);
      settled_[v] = 0;
      queue_.push_back(v);
    }
  }
  // New obstacles.
  for (const Eigen::Vector3i& o : newly_occupied) {
    if (!map_->InMap(o) || !map_->IsOccupied(o)) continue;
    const uint32_t ol = RefOrAllocate(o);
    SetClosest(ol, ol, 0);
    settled_[ol] = 0;
    queue_.push_back(ol);
    ++stats.inserted;
  }
  stats.voxels_changed = static_cast<int64_t>(cleared.size()) + Propagate();
  stats.seconds = std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count();
  return stats;
}

EsdfUpdateStats Esdf::Rebuild() {
  table_.assign(table_.size(), -1);
  bases_.clear();
  neighbours_.clear();
  dist_sq_.clear();
  links_.clear();
  head_.clear();
  settled_.clear();
  queue_.clear();
  queue_head_ = 0;
  return Update(map_->OccupiedVoxels(), {});
}

double Esdf::VoxelDistance(const Eigen::Vector3i& v) const {
  if (!map_->InMap(v)) return options_.max_distance_m;
  const uint32_t r = Ref(v);
  if (r == kNone) return options_.max_distance_m;
  const int32_t sq = dist_sq_[kPad + r];
  if (sq > max_sq_) return options_.max_distance_m;
  return DistVox(sq) * map_->resolution();
}

bool Esdf::ClosestObstacle(const Eigen::Vector3i& v, Eigen::Vector3i* obstacle) const {
  if (!map_->InMap(v)) return false;
  const uint32_t r = Ref(v);
  if (r == kNone) return false;
  const uint32_t c = links_[r].closest;
  if (c == kNone) return false;
  *obstacle = Coords(c);
  return true;
}

double Esdf::Distance(const Eigen::Vector3d& p_m, Eigen::Vector3d* gradient) const {
  // Trilinear interpolation between the 8 voxel centres around p.
  const double res = map_->resolution();
  const Eigen::Vector3d g = (p_m - map_->origin()) / res - Eigen::Vector3d::Constant(0.5);
  // All 8 neighbours outside the map (or p not finite: a diverged optimizer
  // step): the distance is the cap everywhere around, with no gradient.
  if (!((g.array() >= -1.0).all() && (g.array() < map_->dims_vox().cast<double>().array()).all())) {
    if (gradient) gradient->setZero();
    return options_.max_distance_m;
  }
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
