// SPM training shards (dataset.h).
#include "spm_service/dataset.h"

#include <algorithm>
#include <cmath>
#include <cstdio>
#include <cstring>
#include <fstream>
#include <limits>
#include <sstream>

#include "absl/strings/str_cat.h"

namespace predrecon::spm {
namespace {

constexpr char kMagic[8] = {'P', 'R', 'S', 'P', 'M', 'D', 'S', '\n'};
constexpr uint32_t kVersion = 1;

template <typename T>
void Put(std::string* out, T v) {
  char b[sizeof(T)];
  std::memcpy(b, &v, sizeof(T));  // little-endian hosts only (x86-64, arm64)
  out->append(b, sizeof(T));
}

class Reader {
 public:
  explicit Reader(const std::string& data) : data_(data) {}
  template <typename T>
  bool Get(T* v) {
    if (pos_ + sizeof(T) > data_.size()) return false;
    std::memcpy(v, data_.data() + pos_, sizeof(T));
    pos_ += sizeof(T);
    return true;
  }
  bool Points(const Eigen::Vector3f& origin, float step, std::vector<Eigen::Vector3f>* points) {
    uint32_t n = 0;
    if (!Get(&n) || pos_ + std::size_t{n} * 6 > data_.size()) return false;
    points->resize(n);
    for (uint32_t i = 0; i < n; ++i) {
      uint16_t q[3];
      std::memcpy(q, data_.data() + pos_, 6);
      pos_ += 6;
      (*points)[i] = origin + step * Eigen::Vector3f(q[0], q[1], q[2]);
    }
    return true;
  }
  bool AtEnd() const { return pos_ == data_.size(); }

 private:
  const std::string& data_;
  std::size_t pos_ = sizeof(kMagic);
};

void PutPoints(std::string* out, const Eigen::Vector3f& origin, float step, const std::vector<Eigen::Vector3f>& pts) {
  Put<uint32_t>(out, static_cast<uint32_t>(pts.size()));
  for (const Eigen::Vector3f& p : pts) {
    for (int a = 0; a < 3; ++a) {
      const float q = std::round((p[a] - origin[a]) / step);
      Put<uint16_t>(out, static_cast<uint16_t>(std::clamp(q, 0.0f, 65535.0f)));
    }
  }
}

}  // namespace

std::string SplitName(Split split) {
  switch (split) {
    case Split::kTrain: return "train";
    case Split::kVal: return "val";
    case Split::kTest: return "test";
  }
  return "?";
}

std::string FlightKindName(FlightKind kind) {
  switch (kind) {
    case FlightKind::kOneSide: return "one_side";
    case FlightKind::kArc: return "arc";
    case FlightKind::kLowOrbit: return "low_orbit";
    case FlightKind::kFirstLook: return "first_look";
    case FlightKind::kHighPass: return "high_pass";
  }
  return "?";
}

double Uniform(std::mt19937_64& rng, double lo, double hi) {
  return lo + (hi - lo) * (static_cast<double>(rng() >> 11) / static_cast<double>(1ull << 53));
}

namespace {

// Frame k of `frames` as a share of the flight, 0 .. 1 (0.5 for one frame).
double Along(int k, int frames) { return frames == 1 ? 0.5 : static_cast<double>(k) / (frames - 1); }

// Where the ray from the footprint's centre `c` at azimuth `a` leaves the
// footprint (half-extents `half`) grown by `d`: at least d outside it. (An
// ellipse through the grown extents cuts the corners: on a 34 x 26 m block
// 3 m out, a pose at 45 degrees was inside the building.)
Eigen::Vector2d AroundFootprint(const Eigen::Vector2d& c, const Eigen::Vector2d& half, double d, double a) {
  const Eigen::Vector2d u(std::cos(a), std::sin(a));
  double t = std::numeric_limits<double>::infinity();
  for (int i = 0; i < 2; ++i)
    if (std::abs(u[i]) > 1e-9) t = std::min(t, (half[i] + d) / std::abs(u[i]));
  return c + t * u;
}

}  // namespace

PartialFlight RandomFlight(const Bounds3d& bounds, int frames, FlightSet set, std::mt19937_64& rng) {
  PartialFlight f;
  const bool shipped = set == FlightSet::kShipped;
  f.kind = static_cast<FlightKind>(rng() % (shipped ? 3 : kFlightKinds));
  const Eigen::Vector3d c = bounds.center();
  const Eigen::Vector3d half = bounds.sizes() / 2.0;
  const double height = bounds.max().z();
  const double standoff = Uniform(rng, 3.0, 7.0);
  auto add = [&](const Eigen::Vector3d& p) {
    Pose4 pose;
    pose.position_m = p;
    const Eigen::Vector2d to_c = c.head<2>() - p.head<2>();
    pose.yaw_rad = std::atan2(to_c.y(), to_c.x());
    f.poses.push_back(pose);
    const double aim_z = Uniform(rng, 0.3, 0.7) * height;
    f.pitch_rad.push_back(std::clamp(std::atan2(aim_z - p.z(), std::max(to_c.norm() - half.head<2>().minCoeff(), 2.0)),
                                     -0.9, 0.4));
  };
  if (f.kind == FlightKind::kOneSide) {
    const int side = static_cast<int>(rng() % 4);  // facing -y, +x, +y, -x
    const Eigen::Vector2d normals[4] = {{0, -1}, {1, 0}, {0, 1}, {-1, 0}};
    const Eigen::Vector2d n = normals[side], t(-n.y(), n.x());
    const double depth = std::abs(n.x()) * half.x() + std::abs(n.y()) * half.y();
    const double reach = std::abs(t.x()) * half.x() + std::abs(t.y()) * half.y() + standoff;
    const double z0 = Uniform(rng, 1.5, height + 2.0), z1 = Uniform(rng, 1.5, height + 2.0);
    for (int k = 0; k < frames; ++k) {
      const double u = Along(k, frames);
      const Eigen::Vector2d xy = c.head<2>() + n * (depth + standoff) + t * (-reach + 2.0 * reach * u);
      Pose4 pose;
      pose.position_m = Eigen::Vector3d(xy.x(), xy.y(), z0 + (z1 - z0) * u);
      pose.yaw_rad = std::atan2(-n.y(), -n.x());  // face the wall
      f.poses.push_back(pose);
      f.pitch_rad.push_back(std::clamp(std::atan2(0.5 * height - pose.position_m.z(), standoff), -0.9, 0.4));
    }
    return f;
  }
  if (f.kind == FlightKind::kFirstLook) {
    // Take-off beside the building, then a 92-degree turn centred on it, the
    // depth camera at a mission's 17 degrees down.
    const double a = Uniform(rng, -M_PI, M_PI);
    const double d = Uniform(rng, 4.0, 9.0);
    const Eigen::Vector2d xy = AroundFootprint(c.head<2>(), half.head<2>(), d, a);
    const Eigen::Vector3d p(xy.x(), xy.y(), bounds.min().z() + Uniform(rng, 2.5, 5.0));
    const double facing = std::atan2(c.y() - p.y(), c.x() - p.x());
    const double turn = 92.0 * M_PI / 180.0;
    for (int k = 0; k < frames; ++k) {
      const double u = Along(k, frames);
      Pose4 pose;
      pose.position_m = p;
      pose.yaw_rad = NormalizeAngle(facing - turn / 2 + turn * u);
      f.poses.push_back(pose);
      f.pitch_rad.push_back(-17.0 * M_PI / 180.0);
    }
    return f;
  }
  if (f.kind == FlightKind::kHighPass) {
    // A straight pass over the roof, 2-5 m above it, facing along the pass
    // and looking down; it starts and ends outside the footprint.
    const double a = Uniform(rng, -M_PI, M_PI);
    const Eigen::Vector2d dir(std::cos(a), std::sin(a)), side(-dir.y(), dir.x());
    const double reach = half.head<2>().norm() + Uniform(rng, 2.0, 5.0);
    const Eigen::Vector2d mid = c.head<2>() + side * Uniform(rng, -0.5, 0.5) * half.head<2>().minCoeff();
    const double z = bounds.max().z() + Uniform(rng, 2.0, 5.0);
    const double pitch = Uniform(rng, -0.9, -0.5);
    for (int k = 0; k < frames; ++k) {
      const double u = Along(k, frames);
      const Eigen::Vector2d xy = mid + dir * (-reach + 2.0 * reach * u);
      Pose4 pose;
      pose.position_m = Eigen::Vector3d(xy.x(), xy.y(), z);
      pose.yaw_rad = a;
      f.poses.push_back(pose);
      f.pitch_rad.push_back(pitch);
    }
    return f;
  }
  const bool low = f.kind == FlightKind::kLowOrbit;
  const double span = low ? 2.0 * M_PI * (frames - 1) / frames : Uniform(rng, M_PI / 3.0, 5.0 * M_PI / 3.0);
  const double start = Uniform(rng, -M_PI, M_PI);
  const double z = low ? Uniform(rng, 1.2, 2.5) : Uniform(rng, 2.0, height + 4.0);
  for (int k = 0; k < frames; ++k) {
    const double t = Along(k, frames);
    const double a = start + span * t;
    const Eigen::Vector2d xy =
        shipped ? Eigen::Vector2d(c.x() + (half.x() + standoff) * std::cos(a), c.y() + (half.y() + standoff) * std::sin(a))
                : AroundFootprint(c.head<2>(), half.head<2>(), standoff, a);
    add(Eigen::Vector3d(xy.x(), xy.y(), z));
  }
  return f;
}

Split SplitOfBuilding(uint64_t seed, uint32_t building_index, double val_fraction, double test_fraction) {
  // splitmix64 of (seed, index): the split does not depend on how many buildings are generated.
  uint64_t z = seed * 0x9E3779B97F4A7C15ull + building_index + 0x632BE59BD9B4E019ull;
  z = (z ^ (z >> 30)) * 0xBF58476D1CE4E5B9ull;
  z = (z ^ (z >> 27)) * 0x94D049BB133111EBull;
  z ^= z >> 31;
  const double u = static_cast<double>(z >> 11) / static_cast<double>(1ull << 53);
  if (u < test_fraction) return Split::kTest;
  if (u < test_fraction + val_fraction) return Split::kVal;
  return Split::kTrain;
}

absl::Status WriteShard(const std::string& path, const std::vector<BuildingRecord>& records) {
  std::string out(kMagic, sizeof(kMagic));
  Put<uint32_t>(&out, kVersion);
  Put<uint32_t>(&out, static_cast<uint32_t>(records.size()));
  for (const BuildingRecord& r : records) {
    Eigen::AlignedBox3f box;
    auto extend = [&box](const std::vector<Eigen::Vector3f>& pts) -> bool {
      for (const Eigen::Vector3f& p : pts) {
        if (!p.allFinite()) return false;
        box.extend(p);
      }
      return true;
    };
    bool finite = extend(r.target_m);
    for (const PartialView& v : r.views) finite = finite && extend(v.points_m);
    if (!finite) return absl::InvalidArgumentError(absl::StrCat("building ", r.building_index, " has a non-finite point"));
    const Eigen::Vector3f origin = box.isEmpty() ? Eigen::Vector3f::Zero() : box.min();
    const float step = box.isEmpty() ? 1e-3f : std::max(box.sizes().maxCoeff() / 65535.0f, 1e-6f);
    Put<uint32_t>(&out, r.building_index);
    Put<uint64_t>(&out, r.seed);
    Put<uint8_t>(&out, static_cast<uint8_t>(r.split));
    for (int a = 0; a < 3; ++a) Put<float>(&out, origin[a]);
    Put<float>(&out, step);
    PutPoints(&out, origin, step, r.target_m);
    Put<uint32_t>(&out, static_cast<uint32_t>(r.views.size()));
    for (const PartialView& v : r.views) {
      Put<uint8_t>(&out, static_cast<uint8_t>(v.flight));
      Put<uint32_t>(&out, v.frames);
      Put<float>(&out, v.completeness);
      PutPoints(&out, origin, step, v.points_m);
    }
  }
  const std::string tmp = path + ".tmp";
  {
    std::ofstream f(tmp, std::ios::binary | std::ios::trunc);
    if (!f) return absl::UnavailableError(absl::StrCat("cannot write ", tmp));
    f.write(out.data(), static_cast<std::streamsize>(out.size()));
    if (!f) return absl::UnavailableError(absl::StrCat("writing ", tmp, " failed"));
  }
  if (std::rename(tmp.c_str(), path.c_str()) != 0) return absl::UnavailableError(absl::StrCat("cannot rename to ", path));
  return absl::OkStatus();
}

absl::StatusOr<std::vector<BuildingRecord>> ReadShard(const std::string& path) {
  std::string data;
  {
    std::ifstream f(path, std::ios::binary);
    if (!f) return absl::NotFoundError(absl::StrCat("cannot open shard ", path));
    std::ostringstream ss;
    ss << f.rdbuf();
    data = ss.str();
  }
  if (data.size() < sizeof(kMagic) || std::memcmp(data.data(), kMagic, sizeof(kMagic)) != 0) {
    return absl::DataLossError(absl::StrCat(path, ": not an SPM data shard (bad magic)"));
  }
  Reader in(data);
  uint32_t version = 0, count = 0;
  if (!in.Get(&version)) return absl::DataLossError(absl::StrCat(path, ": truncated"));
  if (version != kVersion) {
    return absl::FailedPreconditionError(absl::StrCat(path, ": shard version ", version, ", this build reads ", kVersion));
  }
  if (!in.Get(&count)) return absl::DataLossError(absl::StrCat(path, ": truncated"));
  std::vector<BuildingRecord> records(count);
  const auto truncated = absl::DataLossError(absl::StrCat(path, ": truncated record"));
  for (BuildingRecord& r : records) {
    uint8_t split = 0;
    Eigen::Vector3f origin;
    float step = 0;
    uint32_t views = 0;
    if (!in.Get(&r.building_index) || !in.Get(&r.seed) || !in.Get(&split) || !in.Get(&origin[0]) ||
        !in.Get(&origin[1]) || !in.Get(&origin[2]) || !in.Get(&step) || split > 2) {
      return truncated;
    }
    r.split = static_cast<Split>(split);
    if (!in.Points(origin, step, &r.target_m) || !in.Get(&views) || views > 4096) return truncated;
    r.views.resize(views);
    for (PartialView& v : r.views) {
      uint8_t kind = 0;
      if (!in.Get(&kind) || kind >= kFlightKinds || !in.Get(&v.frames) || !in.Get(&v.completeness) ||
          !in.Points(origin, step, &v.points_m)) {
        return truncated;
      }
      v.flight = static_cast<FlightKind>(kind);
    }
  }
  if (!in.AtEnd()) return absl::DataLossError(absl::StrCat(path, ": trailing bytes"));
  return records;
}

}  // namespace predrecon::spm
