// Area-weighted surface sampling and the exterior test.
#include "sim/ground_truth.h"

#include <algorithm>
#include <cmath>
#include <vector>
#include <thread>
#include <random>

#include "absl/strings/str_cat.h"
#include "core/status_macros.h"

namespace predrecon::sim {
namespace {

double Uniform01(std::mt19937_64& rng) { return static_cast<double>(rng() >> 11) * 0x1.0p-53; }

// Draws area-weighted surface points one by one.
class SurfaceSampler {
 public:
  SurfaceSampler(const TriangleMesh& mesh, uint64_t seed) : mesh_(mesh), rng_(seed) {
    cdf_.reserve(mesh.num_triangles());
    double total = 0;
    for (std::size_t t = 0; t < mesh.num_triangles(); ++t) {
      total += mesh.FaceArea(t);
      cdf_.push_back(total);
    }
  }
  double area() const { return cdf_.empty() ? 0.0 : cdf_.back(); }

  void Draw(Eigen::Vector3d* p, Eigen::Vector3d* n) {
    const double x = Uniform01(rng_) * area();
    std::size_t t = std::upper_bound(cdf_.begin(), cdf_.end(), x) - cdf_.begin();
    t = std::min(t, cdf_.size() - 1);
    // Uniform in the triangle: sqrt-warped barycentric coordinates.
    const double r1 = std::sqrt(Uniform01(rng_)), r2 = Uniform01(rng_);
    const auto& f = mesh_.triangles[t];
    const Eigen::Vector3d& a = mesh_.vertices_m[f[0]];
    const Eigen::Vector3d& b = mesh_.vertices_m[f[1]];
    const Eigen::Vector3d& c = mesh_.vertices_m[f[2]];
    *p = (1 - r1) * a + r1 * (1 - r2) * b + r1 * r2 * c;
    *n = mesh_.FaceNormal(t);
  }

 private:
  const TriangleMesh& mesh_;
  std::mt19937_64 rng_;
  std::vector<double> cdf_;
};

absl::StatusOr<int64_t> TargetCount(const SurfaceSamplingOptions& o, double area) {
  if (o.count > 0) return o.count;
  const double n = std::round(area * o.points_per_m2);
  if (n > 1e8) return absl::InvalidArgumentError(absl::StrCat("sampling would give ", n, " points (limit 1e8)"));
  return static_cast<int64_t>(n);
}

absl::Status CheckInputs(const TriangleMesh& mesh, const SurfaceSamplingOptions& options, double area) {
  RETURN_IF_ERROR(options.Validate());
  RETURN_IF_ERROR(mesh.Validate());
  if (!(area > 0)) return absl::InvalidArgumentError("the mesh has zero surface area");
  return absl::OkStatus();
}

void Push(const Eigen::Vector3d& p, const Eigen::Vector3d& n, PointCloud3f* cloud) {
  cloud->points_m.push_back(p.cast<float>());
  cloud->normals.push_back(n.cast<float>());
}

}  // namespace

absl::Status SurfaceSamplingOptions::Validate() const {
  if (count < 0 || count > 100000000) {
    return absl::InvalidArgumentError("SurfaceSamplingOptions.count must lie in [0, 1e8]");
  }
  if (count == 0 && (!(points_per_m2 > 0) || !std::isfinite(points_per_m2))) {
    return absl::InvalidArgumentError("SurfaceSamplingOptions.points_per_m2 must be positive and finite");
  }
  return absl::OkStatus();
}

absl::StatusOr<PointCloud3f> SampleSurface(const TriangleMesh& mesh, const SurfaceSamplingOptions& options) {
  SurfaceSampler sampler(mesh, options.seed);
  RETURN_IF_ERROR(CheckInputs(mesh, options, sampler.area()));
  ASSIGN_OR_RETURN(const int64_t n, TargetCount(options, sampler.area()));
  PointCloud3f cloud;
  cloud.points_m.reserve(n);
  cloud.normals.reserve(n);
  Eigen::Vector3d p, normal;
  for (int64_t i = 0; i < n; ++i) {
    sampler.Draw(&p, &normal);
    Push(p, normal, &cloud);
  }
  return cloud;
}

bool IsExteriorSurfacePoint(const Renderer& world, const Eigen::Vector3d& p_W, const Eigen::Vector3d& n_W) {
  if (n_W.squaredNorm() < 0.5) return false;  // degenerate face
  const Eigen::Vector3d q = p_W + 0.01 * n_W;
  if (q.z() < 0.005) return false;  // under the ground plane
  const Eigen::Vector3d t1 = n_W.unitOrthogonal();
  const Eigen::Vector3d t2 = n_W.cross(t1);
  const double c = std::cos(40.0 * M_PI / 180.0), s = std::sin(40.0 * M_PI / 180.0);
  const Eigen::Vector3d dirs[3] = {n_W, c * n_W + s * t1, c * n_W - s * (0.5 * t1 + 0.866 * t2)};
  int inside_votes = 0;
  for (const auto& d : dirs) {
    const auto hit = world.Raycast(q, d, 1.0e4);
    if (hit && hit->back_face) ++inside_votes;
  }
  return inside_votes < 2;
}

std::vector<Eigen::Vector3d> OutsideViewpoints(const Bounds3d& bounds, int count) {
  std::vector<Eigen::Vector3d> views;
  if (bounds.isEmpty() || count <= 0) return views;
  const double r = 0.5 * bounds.sizes().norm() + 4.0;
  const Eigen::Vector3d c(bounds.center().x(), bounds.center().y(), bounds.min().z() + 0.5);
  for (int i = 0; i < count; ++i) {
    const double z = (i + 0.5) / count;
    const double ring = std::sqrt(1.0 - z * z);
    const double phi = i * M_PI * (3.0 - std::sqrt(5.0));  // the golden angle
    views.push_back(c + r * Eigen::Vector3d(ring * std::cos(phi), ring * std::sin(phi), z));
  }
  return views;
}

bool IsVisibleFromOutside(const Renderer& world, const Eigen::Vector3d& p_W, const Eigen::Vector3d& n_W,
                          const std::vector<Eigen::Vector3d>& views) {
  const Eigen::Vector3d q = p_W + 0.02 * n_W;
  for (const Eigen::Vector3d& v : views) {
    Eigen::Vector3d d = v - q;
    const double length = d.norm();
    if (length < 1e-6) continue;
    d /= length;
    if (d.dot(n_W) < 0.1) continue;  // more than 84 deg off the normal
    if (!world.Raycast(q, d, length)) return true;
  }
  return false;
}

absl::StatusOr<PointCloud3f> SampleExteriorSurface(const Renderer& world, const TriangleMesh& target,
                                                   const SurfaceSamplingOptions& options) {
  SurfaceSampler sampler(target, options.seed);
  RETURN_IF_ERROR(CheckInputs(target, options, sampler.area()));
  PointCloud3f cloud;
  Eigen::Vector3d p, normal;
  const std::vector<Eigen::Vector3d> views = OutsideViewpoints(target.Bounds(), options.outside_views);
  auto exterior = [&](const Eigen::Vector3d& point, const Eigen::Vector3d& n) {
    return IsExteriorSurfacePoint(world, point, n) && (views.empty() || IsVisibleFromOutside(world, point, n, views));
  };
  if (options.count == 0) {
    ASSIGN_OR_RETURN(const int64_t n, TargetCount(options, sampler.area()));
    // Drawn in order (deterministic), tested on every core.
    std::vector<Eigen::Vector3d> points(n), normals(n);
    for (int64_t i = 0; i < n; ++i) sampler.Draw(&points[i], &normals[i]);
    std::vector<uint8_t> keep(n, 0);
    const int threads = static_cast<int>(std::clamp<int64_t>(std::thread::hardware_concurrency(), 1, 16));
    std::vector<std::thread> pool;
    for (int t = 0; t < threads; ++t) {
      pool.emplace_back([&, t] {
        for (int64_t i = t; i < n; i += threads) keep[i] = exterior(points[i], normals[i]) ? 1 : 0;
      });
    }
    for (auto& th : pool) th.join();
    for (int64_t i = 0; i < n; ++i)
      if (keep[i]) Push(points[i], normals[i], &cloud);
    if (n > 100 && cloud.size() * 50 < static_cast<std::size_t>(n)) {
      return absl::FailedPreconditionError(absl::StrCat("only ", cloud.size(), " of ", n,
                                                        " samples lie on the exterior: is `world` built "
                                                        "from a scene holding this mesh?"));
    }
    return cloud;
  }
  const int64_t max_draws = 50 * options.count + 1000;
  for (int64_t draws = 0; static_cast<int64_t>(cloud.size()) < options.count; ++draws) {
    if (draws >= max_draws) {
      return absl::FailedPreconditionError(absl::StrCat("only ", cloud.size(), " of ", draws,
                                                        " samples lie on the exterior: is `world` built "
                                                        "from a scene holding this mesh?"));
    }
    sampler.Draw(&p, &normal);
    if (exterior(p, normal)) Push(p, normal, &cloud);
  }
  return cloud;
}

}  // namespace predrecon::sim
