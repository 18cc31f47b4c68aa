// Procedural buildings for the simulator: a Houses3K-like generator of
// varied houses (footprints, storeys, roofs, towers, chimneys, porches,
// dormers, balconies), deterministic from a seed, and the named benchmark
// scenes (`palace`, `village_house`, `box_house`).
//
// Frame: world W, z up, metres. Buildings stand on z = 0 and are centred
// on x = y = 0; the main block's long side runs along x and its front
// (door) faces -y. Every part is a closed convex solid wound outwards
// (Material ids tell walls, roofs, windows, doors and trim apart), so a ray
// from outside always hits an outward-facing surface first; parts overlap,
// so the union has hidden interior faces (ground_truth.h can drop them).
#pragma once

#include <cstdint>
#include <string>
#include <vector>

#include "absl/status/status.h"
#include "absl/status/statusor.h"
#include "sim/mesh.h"
#include "sim/scene.h"

namespace predrecon::sim {

enum class Footprint { kRectangle, kL, kT, kU, kCourtyard };
enum class RoofShape { kFlat, kGable, kHip, kMansard, kDome };
enum class TowerRoof { kCone, kDome, kFlat };

struct BuildingSpec {
  Footprint footprint = Footprint::kRectangle;
  double length_m = 12.0;     // x extent of the walls' footprint
  double width_m = 9.0;       // y extent of the walls' footprint
  double wing_width_m = 5.0;  // depth of each wing of L / T / U / courtyard footprints
  int storeys = 2;            // 1..6
  double storey_height_m = 3.0;

  RoofShape roof = RoofShape::kGable;  // on every wing; kDome: flat roof with a dome on the main block
  double roof_pitch_rad = 0.6;         // gable / hip slope (mansard's upper slope is fixed at 0.3 rad)
  double roof_overhang_m = 0.3;
  bool central_dome = false;  // a drum and dome on the centre of the main block, whatever `roof`
  double dome_radius_m = 0.0;  // 0: chosen from the main block's depth

  int towers = 0;  // round towers at up to 4 outer corners of the footprint
  double tower_radius_m = 1.4;
  int tower_extra_storeys = 1;  // towers rise this many storeys above the walls
  TowerRoof tower_roof = TowerRoof::kCone;

  int chimneys = 0;       // 0..4, on gable / hip / mansard roofs
  bool porch = false;     // posts and a roof in front of the door
  bool dormers = false;   // on the front slope of gable / hip roofs
  bool balconies = false; // on upper storeys of the front wall
  bool storey_bands = false;  // trim bands, plinth and cornice
  bool annex = false;     // a one-storey gabled side wing at +x
  double annex_length_m = 4.0;
  double annex_width_m = 5.0;

  double window_width_m = 1.0;
  double window_height_m = 1.3;
  double window_spacing_m = 2.6;  // centre to centre, along a wall

  // OK, or kInvalidArgument naming the violated constraint: sizes in
  // [4, 60] m, wing width within the footprint, 1..6 storeys of 2..6 m,
  // pitch in [0.1, 1.2] rad, counts in range, window fitting a storey.
  absl::Status Validate() const;
};

// The building for `spec`. Errors: those of spec.Validate().
absl::StatusOr<TriangleMesh> GenerateBuilding(const BuildingSpec& spec);

// A random, valid spec drawn from `seed` (std::mt19937_64 with our own
// uniform mapping, so the same seed gives the same building on every
// platform). Overall sizes 6..40 m.
BuildingSpec RandomBuildingSpec(uint64_t seed);

// "box_house" (about 6 x 5 x 5 m, flat roof), "palace" (about 25 x 15 x 14 m:
// U-shaped main block and wings, corner towers, hip roofs, a dome) and
// "village_house" (about 14 x 11 x 12 m: gable roof, annex, chimney, porch).
std::vector<std::string> BuiltInSceneNames();
// Spec of a built-in scene. Errors: kNotFound naming the known scenes.
absl::StatusOr<BuildingSpec> BuiltInBuildingSpec(const std::string& name);
// The built-in scene `name` (BuiltInBuildingSpec + GenerateBuilding + MakeScene).
absl::StatusOr<Scene> BuiltInScene(const std::string& name);
// A scene of RandomBuildingSpec(seed), named "random_<seed>".
absl::StatusOr<Scene> RandomScene(uint64_t seed);
// The scene a tool's --scene and --seed name: RandomScene(seed) for seed >= 0
// or a name "seed:N" (RandomScene(N)), else an .obj / .ply mesh file (LoadSceneFromFile, centred on the ground when
// place_on_ground), else BuiltInScene(name).
absl::StatusOr<Scene> LoadNamedScene(const std::string& name, int64_t seed = -1, bool place_on_ground = true);

}  // namespace predrecon::sim
