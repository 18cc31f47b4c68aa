#include "planner_service/uncovered.h"

#include <cmath>

#include <Eigen/Eigenvalues>

#include "absl/container/flat_hash_map.h"

namespace predrecon::planner {
namespace {

// Buckets points in cubes of `cell` metres for radius queries.
class PointGrid {
 public:
  PointGrid(const std::vector<Eigen::Vector3f>& points, float cell) : points_(points), cell_(cell) {
    for (uint32_t i = 0; i < points.size(); ++i) cells_[Key(Cell(points[i]))].push_back(i);
  }
  template <typename F>
  void ForEachWithin(const Eigen::Vector3f& p, float radius, F&& f) const {
    const Eigen::Vector3i lo = Cell(p - Eigen::Vector3f::Constant(radius));
    const Eigen::Vector3i hi = Cell(p + Eigen::Vector3f::Constant(radius));
    const float r2 = radius * radius;
    for (int z = lo.z(); z <= hi.z(); ++z)
      for (int y = lo.y(); y <= hi.y(); ++y)
        for (int x = lo.x(); x <= hi.x(); ++x) {
          auto it = cells_.find(Key({x, y, z}));
          if (it == cells_.end()) continue;
          for (uint32_t i : it->second)
            if ((points_[i] - p).squaredNorm() <= r2) f(i);
        }
  }

 private:
  Eigen::Vector3i Cell(const Eigen::Vector3f& p) const { return (p / cell_).array().floor().cast<int>(); }
  static int64_t Key(const Eigen::Vector3i& c) {
    return (int64_t{c.x() & 0x1fffff} << 42) | (int64_t{c.y() & 0x1fffff} << 21) | int64_t{c.z() & 0x1fffff};
  }
  const std::vector<Eigen::Vector3f>& points_;
  float cell_;
  absl::flat_hash_map<int64_t, std::vector<uint32_t>> cells_;
};

}  // namespace

absl::Status UncoveredOptions::Validate() const {
  if (!(observed_radius_m >= 0)) return absl::InvalidArgumentError("observed_radius_m: must be >= 0");
  if (!(normal_radius_m > 0)) return absl::InvalidArgumentError("normal_radius_m: must be > 0");
  if (!std::isfinite(ground_height_m) || !(ground_margin_m >= 0)) {
    return absl::InvalidArgumentError("ground_height_m, ground_margin_m: must be finite, margin >= 0");
  }
  if (covered_views < 1) return absl::InvalidArgumentError("covered_views: must be >= 1");
  return absl::OkStatus();
}

std::vector<Eigen::Vector3f> EstimateNormals(const std::vector<Eigen::Vector3f>& points, double radius_m,
                                             const Eigen::Vector3f& interior_m) {
  std::vector<Eigen::Vector3f> normals(points.size(), Eigen::Vector3f::Zero());
  const PointGrid grid(points, static_cast<float>(radius_m));
  for (std::size_t i = 0; i < points.size(); ++i) {
    Eigen::Vector3d sum = Eigen::Vector3d::Zero();
    Eigen::Matrix3d sum2 = Eigen::Matrix3d::Zero();
    int n = 0;
    grid.ForEachWithin(points[i], static_cast<float>(radius_m), [&](uint32_t j) {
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
    normals[i] = normal.allFinite() ? normal : Eigen::Vector3f::Zero();
  }
  return normals;
}

UncoveredSurface ExtractUncoveredSurface(const VoxelMap& map, const PointCloud3f& prediction,
                                         const UncoveredOptions& options,
                                         const std::function<bool(const Eigen::Vector3d&)>& inside) {
  UncoveredSurface out;
  const float ground = static_cast<float>(options.ground_height_m + options.ground_margin_m);

  // Observed surface voxels seen from too few viewpoints.
  const std::vector<Eigen::Vector3i> occupied = map.OccupiedVoxels();
  for (const Eigen::Vector3i& v : occupied) {
    const Eigen::Vector3f p = map.VoxelCenter(v).cast<float>();
    if (p.z() < ground) continue;
    ++out.observed_surface_voxels;
    if (map.ObservationCount(v) >= options.covered_views) {
      ++out.covered_surface_voxels;
      continue;
    }
    out.points.push_back({p, map.SurfaceNormal(v), false});
    ++out.observed_points;
  }

  // Predicted points the map has not observed.
  if (!prediction.empty()) {
    Eigen::Vector3f centroid = Eigen::Vector3f::Zero();
    for (const auto& p : prediction.points_m) centroid += p;
    centroid /= static_cast<float>(prediction.size());
    const std::vector<Eigen::Vector3f> normals = prediction.has_normals()
                                                     ? prediction.normals
                                                     : EstimateNormals(prediction.points_m, options.normal_radius_m,
                                                                       centroid);
    const int r_vox = static_cast<int>(std::ceil(options.observed_radius_m / map.resolution()));
    const double r2 = options.observed_radius_m * options.observed_radius_m;
    for (std::size_t i = 0; i < prediction.size(); ++i) {
      const Eigen::Vector3f& p = prediction.points_m[i];
      if (p.z() < ground) continue;
      const Eigen::Vector3d pd = p.cast<double>();
      const Eigen::Vector3i v = map.VoxelIndex(pd);
      if (map.State(v) == VoxelState::kFree) continue;  // known free: the prediction is wrong there
      bool observed = false;
      for (int dz = -r_vox; dz <= r_vox && !observed; ++dz)
        for (int dy = -r_vox; dy <= r_vox && !observed; ++dy)
          for (int dx = -r_vox; dx <= r_vox && !observed; ++dx) {
            const Eigen::Vector3i u = v + Eigen::Vector3i(dx, dy, dz);
            if (map.IsOccupied(u) && (map.VoxelCenter(u) - pd).squaredNorm() <= r2) observed = true;
          }
      if (observed) continue;
      Eigen::Vector3f normal = normals[i];
      if (inside && normal.squaredNorm() > 0) {
        // Point the normal out of the internal space.
        const Eigen::Vector3d probe = pd + normal.cast<double>() * map.resolution() * 3;
        if (inside(probe)) normal = -normal;
      }
      out.points.push_back({p, normal, true});
      ++out.predicted_points;
    }
  }
  return out;
}

}  // namespace predrecon::planner
