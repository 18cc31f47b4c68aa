// Scene assembly: target bounds and the ground quad.
#include "sim/scene.h"

#include <cmath>

#include "absl/strings/str_cat.h"
#include "core/status_macros.h"

namespace predrecon::sim {

absl::StatusOr<Scene> MakeScene(std::string name, TriangleMesh target, const SceneOptions& options) {
  if (!(options.ground_margin_m > 0) || !std::isfinite(options.ground_margin_m)) {
    return absl::InvalidArgumentError("SceneOptions.ground_margin_m must be positive and finite");
  }
  if (absl::Status s = target.Validate(); !s.ok()) {
    return absl::InvalidArgumentError(absl::StrCat("scene '", name, "': ", s.message()));
  }
  if (options.place_on_ground) {
    const Bounds3d b = target.Bounds();
    const Eigen::Vector3d shift(-b.center().x(), -b.center().y(), -b.min().z());
    for (auto& v : target.vertices_m) v += shift;
  }
  Scene scene;
  scene.name = std::move(name);
  scene.target_bounds = target.Bounds();
  scene.target = std::move(target);
  const Bounds3d& b = scene.target_bounds;
  const double m = options.ground_margin_m;
  const double x0 = b.min().x() - m, x1 = b.max().x() + m;
  const double y0 = b.min().y() - m, y1 = b.max().y() + m;
  TriangleMesh& g = scene.ground;
  g.vertices_m = {{x0, y0, 0}, {x1, y0, 0}, {x1, y1, 0}, {x0, y1, 0}};
  g.AddTriangle(0, 1, 2, MaterialId(Material::kGround));  // counter-clockwise from above: normal +z
  g.AddTriangle(0, 2, 3, MaterialId(Material::kGround));
  return scene;
}

absl::StatusOr<Scene> LoadSceneFromFile(const std::string& path, const SceneOptions& options) {
  ASSIGN_OR_RETURN(TriangleMesh mesh, LoadMesh(path));
  std::string stem = path.substr(path.find_last_of('/') == std::string::npos ? 0 : path.find_last_of('/') + 1);
  if (const auto dot = stem.find_last_of('.'); dot != std::string::npos && dot > 0) stem = stem.substr(0, dot);
  return MakeScene(stem, std::move(mesh), options);
}

}  // namespace predrecon::sim
