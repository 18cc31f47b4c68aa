// Training pairs for the SPM (issue 4): partial clouds as a drone has them
// mid-flight and the complete target cloud of the same building, in compact
// binary shards listed by a manifest.
//
// Shard file (little-endian): 8-byte magic "PRSPMDS\n", uint32 version (1),
// uint32 record count, then per building record: uint32 building index,
// uint64 building seed, uint8 split (0 train, 1 val, 2 test), float32
// quantisation origin (3) and step (1, metres), the ground-truth cloud and
// the partial views, each point as three uint16 (origin + q * step, ~1 mm
// for a 60 m building). Ground truth: uint32 count + points. Views: uint32
// view count, then per view: uint8 flight kind, uint32 frames, float32
// completeness, uint32 count + points.
//
// Frames and units: world frame of the building's scene, metres.
#pragma once

#include <cstdint>
#include <random>
#include <string>
#include <vector>

#include "absl/status/status.h"
#include "absl/status/statusor.h"
#include "core/geometry.h"

namespace predrecon::spm {

enum class Split : uint8_t { kTrain = 0, kVal = 1, kTest = 2 };
std::string SplitName(Split split);

// How the drone flew to see the partial view. kFirstLook is a mission's
// start: one place beside the building, the camera turning 92 degrees to
// face it (what the SPM gets first); kHighPass a straight pass over the roof
// looking down.
enum class FlightKind : uint8_t { kOneSide = 0, kArc = 1, kLowOrbit = 2, kFirstLook = 3, kHighPass = 4 };
inline constexpr int kFlightKinds = 5;
std::string FlightKindName(FlightKind kind);

// A flight's depth-camera poses: the drone's pose and the camera's pitch
// (radians, negative down) per frame.
struct PartialFlight {
  FlightKind kind = FlightKind::kOneSide;
  std::vector<Pose4> poses;
  std::vector<double> pitch_rad;
};

// Which flights RandomFlight draws from. kShipped: one side, arc and low
// orbit as the shipped weights' data had them (models/MODEL_CARD.md; the
// orbits on an ellipse through the footprint grown by the standoff, which
// cuts a large block's corners). kMissions: all five kinds, every pose
// outside the bounds.
enum class FlightSet { kShipped, kMissions };

// A uniform draw from [lo, hi) (53 random bits of `rng`): the data tool's
// draws and RandomFlight's.
double Uniform(std::mt19937_64& rng, double lo, double hi);

// A random partial flight of `frames` poses around a building with `bounds`
// (world frame, metres; the ground at bounds.min().z()), its kind drawn
// uniformly from `set`.
PartialFlight RandomFlight(const Bounds3d& bounds, int frames, FlightSet set, std::mt19937_64& rng);

struct PartialView {
  FlightKind flight = FlightKind::kOneSide;
  uint32_t frames = 0;         // depth frames integrated
  float completeness = 0.0f;   // fraction of ground-truth points within 2 voxels of the map's surface
  std::vector<Eigen::Vector3f> points_m;  // M_C: down-sampled surface voxels, at most N_C
};

struct BuildingRecord {
  uint32_t building_index = 0;
  uint64_t seed = 0;  // sim::RandomBuildingSpec(seed)
  Split split = Split::kTrain;
  std::vector<Eigen::Vector3f> target_m;  // complete exterior surface samples
  std::vector<PartialView> views;
};

// Writes records as one shard (atomically: a temporary file, then rename).
// The quantisation step is the record's largest extent / 65535 (about 1 mm
// for a 60 m building). Errors: UNAVAILABLE when the file cannot be written;
// INVALID_ARGUMENT for non-finite points.
absl::Status WriteShard(const std::string& path, const std::vector<BuildingRecord>& records);

// Reads a shard. Errors: NOT_FOUND, DATA_LOSS for a bad magic or a truncated
// file, FAILED_PRECONDITION for another version.
absl::StatusOr<std::vector<BuildingRecord>> ReadShard(const std::string& path);

// The split of building i: deterministic hash of (seed, i); about
// val_fraction and test_fraction of buildings go to val and test.
Split SplitOfBuilding(uint64_t seed, uint32_t building_index, double val_fraction, double test_fraction);

}  // namespace predrecon::spm
