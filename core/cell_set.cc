#include "core/cell_set.h"

#include <cmath>

#include "absl/strings/str_cat.h"
#include "predrecon/v1/planner.pb.h"

namespace predrecon {

bool CellKey(const Eigen::Vector3d& p_m, double cell_m, uint64_t* key) {
  if (!(cell_m > 0) || !p_m.allFinite()) return false;
  uint64_t k = 0;
  for (int a = 0; a < 3; ++a) {
    const double c = std::floor(p_m[a] / cell_m);
    if (!(c >= -kCellAxisLimit && c < kCellAxisLimit)) return false;
    k = (k << 21) | static_cast<uint64_t>(static_cast<int64_t>(c) + kCellAxisLimit);
  }
  *key = k;
  return true;
}

std::string EncodeCellKeys(const std::vector<uint64_t>& sorted_keys) {
  std::string out;
  out.reserve(sorted_keys.size() * 2);
  uint64_t last = 0;
  bool first = true;
  for (uint64_t k : sorted_keys) {
    // The first key as it is (+1, so no delta is 0), then the steps.
    uint64_t d = first ? k + 1 : k - last;
    first = false;
    last = k;
    while (d >= 0x80) {
      out.push_back(static_cast<char>((d & 0x7f) | 0x80));
      d >>= 7;
    }
    out.push_back(static_cast<char>(d));
  }
  return out;
}

absl::StatusOr<std::vector<uint64_t>> DecodeCellKeys(const std::string& bytes, const std::string& field) {
  std::vector<uint64_t> keys;
  uint64_t last = 0;
  std::size_t i = 0;
  while (i < bytes.size()) {
    uint64_t d = 0;
    int shift = 0;
    while (true) {
      if (i >= bytes.size()) return absl::InvalidArgumentError(absl::StrCat(field, ": truncated varint"));
      if (shift > 56) return absl::InvalidArgumentError(absl::StrCat(field, ": varint longer than 9 bytes"));
      const auto b = static_cast<uint8_t>(bytes[i++]);
      d |= static_cast<uint64_t>(b & 0x7f) << shift;
      shift += 7;
      if ((b & 0x80) == 0) break;
    }
    if (d == 0) return absl::InvalidArgumentError(absl::StrCat(field, ": keys not ascending"));
    const uint64_t k = keys.empty() ? d - 1 : last + d;
    if ((!keys.empty() && k <= last) || k >= (uint64_t{1} << 63)) {
      return absl::InvalidArgumentError(absl::StrCat(field, ": key out of range"));
    }
    keys.push_back(k);
    last = k;
  }
  return keys;
}

absl::StatusOr<std::vector<uint64_t>> DecodeCellSet(const v1::CellSet& set, const std::string& field) {
  if (set.keys().empty() && set.count() == 0) return std::vector<uint64_t>();
  if (!(set.cell_m() >= 0.01 && set.cell_m() <= 100.0)) {
    return absl::InvalidArgumentError(absl::StrCat(field, ".cell_m: must be in [0.01, 100]"));
  }
  auto keys = DecodeCellKeys(set.keys(), absl::StrCat(field, ".keys"));
  if (!keys.ok()) return keys.status();
  if (keys->size() != set.count()) {
    return absl::InvalidArgumentError(
        absl::StrCat(field, ".count: ", set.count(), " but the keys hold ", keys->size(), " cells"));
  }
  return keys;
}

void SetCellSet(const std::vector<uint64_t>& sorted_keys, double cell_m, v1::CellSet* set) {
  set->set_cell_m(cell_m);
  set->set_count(static_cast<uint32_t>(sorted_keys.size()));
  set->set_keys(EncodeCellKeys(sorted_keys));
}

}  // namespace predrecon
