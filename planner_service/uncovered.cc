#include "planner_service/uncovered.h"

#include <cmath>
#include <algorithm>
#include <memory>
#include <optional>

#include <Eigen/Eigenvalues>

#include "core/point_grid.h"

namespace predrecon::planner {

absl::Status UncoveredOptions::Validate() const {
  if (!(observed_radius_m >= 0)) return absl::InvalidArgumentError("observed_radius_m: must be >= 0");
  if (!(normal_radius_m > 0)) return absl::InvalidArgumentError("normal_radius_m: must be > 0");
  if (!std::isfinite(ground_height_m) || !(ground_margin_m >= 0)) {
    return absl::InvalidArgumentError("ground_height_m, ground_margin_m: must be finite, margin >= 0");
  }
  if (covered_views < 1) return absl::InvalidArgumentError("covered_views: must be >= 1");
  if (!(hidden_radius_m >= 0)) return absl::InvalidArgumentError("hidden_radius_m: must be >= 0");
  if (!(min_normal_z >= -1.0 && min_normal_z <= 1.0)) return absl::InvalidArgumentError("min_normal_z: must be in [-1, 1]");
  return absl::OkStatus();
}

namespace {

// The PCA normal of points[i] over its neighbours in `grid`.
Eigen::Vector3f NormalAt(const std::vector<Eigen::Vector3f>& points, const PointGrid& grid, std::size_t i,
                         float radius_m, const Eigen::Vector3f& interior_m) {
  Eigen::Vector3d sum = Eigen::Vector3d::Zero();
  Eigen::Matrix3d sum2 = Eigen::Matrix3d::Zero();
  int n = 0;
  grid.ForEachWithin(points[i], radius_m, [&](uint32_t j) {
    const Eigen::Vector3d d = (points[j] - points[i]).cast<double>();
    sum += d;
    sum2 += d * d.transpose();
    ++n;
  });
  const Eigen::Vector3f away = points[i] - interior_m;
  Eigen::Vector3f normal = away.normalized();
  if (n >= 3) {
    const Eigen::Vector3d mean = sum / n;
    const Eigen::Matrix3d cov = sum2 / n - mean * mean.transpose();
    Eigen::SelfAdjointEigenSolver<Eigen::Matrix3d> eig(cov);
    normal = eig.eigenvectors().col(0).cast<float>();
    if (normal.dot(away) < 0) normal = -normal;
  }
  return normal.allFinite() ? normal : Eigen::Vector3f::Zero();
}

// True when the way out of p along its outward normal meets an occupied
// voxel within radius_m: p lies behind (inside) a surface the map has seen.
bool OccludedAlongNormal(const VoxelMap& map, VoxelMap::StateReader& state, const Eigen::Vector3d& p,
                         const Eigen::Vector3f& normal, double radius_m) {
  if (normal.squaredNorm() < 0.25f) return false;
  const Eigen::Vector3d n = normal.cast<double>().normalized();
  const double step = 0.5 * map.resolution();
  for (double t = step; t <= radius_m + 1e-9; t += step) {
    if (state(map.VoxelIndex(p + t * n)) == VoxelState::kOccupied) return true;
  }
  return false;
}

// The voxel offsets d in [-r_vox, r_vox]^3 whose centre can lie within
// radius_m of a point in the voxel at offset 0 (the nearest possible
// distance per axis is |d| - 1/2 voxel, less a margin for rounding), the
// nearest first: a search for any occupied voxel in the ball stops sooner.
std::vector<Eigen::Vector3i> BallOffsets(int r_vox, double radius_m, double resolution_m) {
  std::vector<std::pair<int, Eigen::Vector3i>> found;
  const double r = radius_m / resolution_m;
  for (int dz = -r_vox; dz <= r_vox; ++dz)
    for (int dy = -r_vox; dy <= r_vox; ++dy)
      for (int dx = -r_vox; dx <= r_vox; ++dx) {
        double gap2 = 0.0;
        for (int d : {dx, dy, dz}) {
          const double gap = std::max(0.0, std::abs(d) - 0.5 - 0.01);
          gap2 += gap * gap;
        }
        if (gap2 <= r * r + 1e-9) found.push_back({dx * dx + dy * dy + dz * dz, Eigen::Vector3i(dx, dy, dz)});
      }
  std::stable_sort(found.begin(), found.end(), [](const auto& a, const auto& b) { return a.first < b.first; });
  std::vector<Eigen::Vector3i> out;
  for (const auto& f : found) out.push_back(f.second);
  return out;
}

bool FacesGround(const Eigen::Vector3f& normal, double min_normal_z) {
  return min_normal_z > -1.0 && normal.squaredNorm() > 0.25f && normal.normalized().z() < min_normal_z;
}

}  // namespace

std::vector<Eigen::Vector3f> EstimateNormals(const std::vector<Eigen::Vector3f>& points, double radius_m,
                                             const Eigen::Vector3f& interior_m) {
  std::vector<Eigen::Vector3f> normals(points.size(), Eigen::Vector3f::Zero());
  const PointGrid grid(points, static_cast<float>(radius_m));
  for (std::size_t i = 0; i < points.size(); ++i)
    normals[i] = NormalAt(points, grid, i, static_cast<float>(radius_m), interior_m);
  return normals;
}

UncoveredSurface ExtractUncoveredSurface(const VoxelMap& map, const PointCloud3f& prediction,
                                         const UncoveredOptions& options,
                                         const std::function<bool(const Eigen::Vector3d&)>& inside) {
  return ExtractUncoveredSurface(map, map.OccupiedVoxels(), prediction, options, inside);
}

UncoveredSurface ExtractUncoveredSurface(const VoxelMap& map, const std::vector<Eigen::Vector3i>& occupied,
                                         const PointCloud3f& prediction, const UncoveredOptions& options,
                                         const std::function<bool(const Eigen::Vector3d&)>& inside,
                                         const std::vector<uint16_t>* observation_counts) {
  UncoveredSurface out = ExtractObservedUncovered(map, occupied, options, observation_counts);
  AppendUncovered(ExtractPredictedUncovered(map, prediction, options, inside), &out);
  return out;
}

void AppendUncovered(const UncoveredSurface& part, UncoveredSurface* into) {
  into->points.insert(into->points.end(), part.points.begin(), part.points.end());
  into->predicted_points += part.predicted_points;
  into->observed_points += part.observed_points;
  into->observed_surface_voxels += part.observed_surface_voxels;
  into->covered_surface_voxels += part.covered_surface_voxels;
  into->hidden_points += part.hidden_points;
  into->unviewable_points += part.unviewable_points;
}

UncoveredSurface ExtractObservedUncovered(const VoxelMap& map, const std::vector<Eigen::Vector3i>& occupied,
                                          const UncoveredOptions& options,
                                          const std::vector<uint16_t>* observation_counts) {
  UncoveredSurface out;
  const float ground = static_cast<float>(options.ground_height_m + options.ground_margin_m);
  if (observation_counts != nullptr && observation_counts->size() != occupied.size()) observation_counts = nullptr;

  // Observed surface voxels seen from too few viewpoints.
  for (std::size_t k = 0; k < occupied.size(); ++k) {
    const Eigen::Vector3i& v = occupied[k];
    const Eigen::Vector3f p = map.VoxelCenter(v).cast<float>();
    if (p.z() < ground) continue;
    ++out.observed_surface_voxels;
    const int count = observation_counts != nullptr ? (*observation_counts)[k] : map.ObservationCount(v);
    if (count >= options.covered_views) {
      ++out.covered_surface_voxels;
      continue;
    }
    const Eigen::Vector3f normal = map.SurfaceNormal(v);
    if (FacesGround(normal, options.min_normal_z)) {
      ++out.unviewable_points;
      continue;
    }
    out.points.push_back({p, normal, false});
    ++out.observed_points;
  }
  return out;
}

UncoveredSurface ExtractPredictedUncovered(const VoxelMap& map, const PointCloud3f& prediction,
                                           const UncoveredOptions& options,
                                           const std::function<bool(const Eigen::Vector3d&)>& inside) {
  UncoveredSurface out;
  const float ground = static_cast<float>(options.ground_height_m + options.ground_margin_m);
  if (!prediction.empty()) {
    Eigen::Vector3f centroid = Eigen::Vector3f::Zero();
    for (const auto& p : prediction.points_m) centroid += p;
    centroid /= static_cast<float>(prediction.size());
    // Normals (when the prediction has none) only for the points that stay
    // uncovered, from the neighbours among all of M_P: the same normals as
    // EstimateNormals() gives them.
    std::unique_ptr<PointGrid> grid;
    if (!prediction.has_normals())
      grid = std::make_unique<PointGrid>(prediction.points_m, static_cast<float>(options.normal_radius_m));
    const int r_vox = static_cast<int>(std::ceil(options.observed_radius_m / map.resolution()));
    const double r2 = options.observed_radius_m * options.observed_radius_m;
    const std::vector<Eigen::Vector3i> ball = BallOffsets(r_vox, options.observed_radius_m, map.resolution());
    VoxelMap::StateReader state(map);
    for (std::size_t i = 0; i < prediction.size(); ++i) {
      const Eigen::Vector3f& p = prediction.points_m[i];
      if (p.z() < ground) continue;
      const Eigen::Vector3d pd = p.cast<double>();
      const Eigen::Vector3i v = map.VoxelIndex(pd);
      if (state(v) == VoxelState::kFree) continue;  // known free: the prediction is wrong there
      bool observed = false;
      for (const Eigen::Vector3i& d : ball) {
        const Eigen::Vector3i u = v + d;
        if (state(u) == VoxelState::kOccupied && (map.VoxelCenter(u) - pd).squaredNorm() <= r2) {
          observed = true;
          break;
        }
      }
      if (observed) continue;
      Eigen::Vector3f normal =
          grid == nullptr ? prediction.normals[i]
                          : NormalAt(prediction.points_m, *grid, i, static_cast<float>(options.normal_radius_m), centroid);
      if (inside && normal.squaredNorm() > 0) {
        // Point the normal out of the internal space.
        const Eigen::Vector3d probe = pd + normal.cast<double>() * map.resolution() * 3;
        if (inside(probe)) normal = -normal;
      }
      if (options.hidden_radius_m > 0 && OccludedAlongNormal(map, state, pd, normal, options.hidden_radius_m)) {
        ++out.hidden_points;
        continue;
      }
      if (FacesGround(normal, options.min_normal_z)) {
        ++out.unviewable_points;
        continue;
      }
      out.points.push_back({p, normal, true});
      ++out.predicted_points;
    }
  }
  return out;
}

}  // namespace predrecon::planner
