// A simulator scene: the target building mesh, a ground plane and the
// target's bounds. The renderer, the UAV's collision checks and the ground
// truth all work on one Scene.
//
// Frame: world W, z up, metres; the ground is the plane z = 0.
#pragma once

#include <string>

#include "absl/status/statusor.h"
#include "core/geometry.h"
#include "sim/mesh.h"

namespace predrecon::sim {

struct Scene {
  std::string name;
  TriangleMesh target;     // the building to reconstruct
  TriangleMesh ground;     // a large quad at z = 0, Material::kGround, facing up
  Bounds3d target_bounds;  // axis-aligned bounds of `target`
};

struct SceneOptions {
  // The ground quad reaches this far beyond the target's bounds on every
  // side, metres.
  double ground_margin_m = 60.0;
  // When true, the mesh is moved so its bounds are centred on x = y = 0 and
  // its lowest point lies on z = 0 (for meshes in arbitrary frames).
  bool place_on_ground = false;
};

// Builds a scene around `target`. Errors: kInvalidArgument when the mesh
// fails TriangleMesh::Validate() or `options` are invalid.
absl::StatusOr<Scene> MakeScene(std::string name, TriangleMesh target, const SceneOptions& options = {});

// Loads an OBJ / PLY building (LoadMesh) as a scene named after the file's
// stem. Errors: those of LoadMesh and MakeScene.
absl::StatusOr<Scene> LoadSceneFromFile(const std::string& path, const SceneOptions& options = {});

}  // namespace predrecon::sim
