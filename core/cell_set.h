// A growing set of cells of a 3-D grid, carried in a request (MissionState's
// coverage progress, planner.proto CellSet): the cells' keys in ascending
// order, delta-coded as varints, so a set of a few thousand surface cells
// costs a few kilobytes on the wire.
//
// A cell is (floor(x / cell_m), floor(y / cell_m), floor(z / cell_m)), each
// within +-2^20 (kWorldLimit_m at cells of 0.01 m or more), packed 21 bits
// per axis into a key.
#pragma once

#include <cstdint>
#include <string>
#include <vector>

#include <Eigen/Core>

#include "absl/status/statusor.h"

namespace predrecon {

namespace v1 {
class CellSet;
}  // namespace v1

inline constexpr int64_t kCellAxisLimit = int64_t{1} << 20;

// The key of the cell holding `p_m`; false when a coordinate is not finite
// or the cell lies beyond kCellAxisLimit.
bool CellKey(const Eigen::Vector3d& p_m, double cell_m, uint64_t* key);

// Ascending, distinct keys as CellSet.keys, and back. Decode refuses bytes
// that are not such a sequence (a truncated varint, a delta of 0, a key past
// 63 bits), naming `field`.
std::string EncodeCellKeys(const std::vector<uint64_t>& sorted_keys);
absl::StatusOr<std::vector<uint64_t>> DecodeCellKeys(const std::string& bytes, const std::string& field);

// The set's keys after checking that count and cell_m agree with them.
absl::StatusOr<std::vector<uint64_t>> DecodeCellSet(const v1::CellSet& set, const std::string& field);
// `set` holds `sorted_keys` at `cell_m`.
void SetCellSet(const std::vector<uint64_t>& sorted_keys, double cell_m, v1::CellSet* set);

}  // namespace predrecon
