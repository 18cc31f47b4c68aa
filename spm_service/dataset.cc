// SPM training shards (dataset.h).
#include "spm_service/dataset.h"

#include <algorithm>
#include <cmath>
#include <cstdio>
#include <cstring>
#include <fstream>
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
  }
  return "?";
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
      if (!in.Get(&kind) || kind > 2 || !in.Get(&v.frames) || !in.Get(&v.completeness) ||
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
