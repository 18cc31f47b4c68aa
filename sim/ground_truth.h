// Ground truth of a scene's target: uniform, area-weighted samples of its
// surface with their face normals, for reconstruction evaluation (Tanks and
// Temples style) and as the SPM's training target.
//
// Frame: world W, metres; normals are unit face normals (outward for the
// generator's closed meshes). Deterministic from the seed.
#pragma once

#include <cstdint>

#include "absl/status/status.h"
#include "absl/status/statusor.h"
#include "core/geometry.h"
#include "sim/mesh.h"
#include "sim/renderer.h"

namespace predrecon::sim {

struct SurfaceSamplingOptions {
  double points_per_m2 = 100.0;  // density, used when count == 0
  int64_t count = 0;             // > 0: exactly this many points
  uint64_t seed = 0;
  // SampleExteriorSurface also requires a sample to be visible from at least
  // one of this many viewpoints on a dome round the target (0: off): floors
  // and ceilings of closed storeys pass the ray test of
  // IsExteriorSurfacePoint but no camera outside can see them.
  int outside_views = 160;

  // OK, or kInvalidArgument: density not positive/finite (with count 0),
  // count negative or above 100 million.
  absl::Status Validate() const;
};

// Samples `mesh`'s faces uniformly by area (std::mt19937_64, own uniform
// mapping: identical on every platform). With a density the count is
// round(area * points_per_m2). Errors: kInvalidArgument for bad options, an
// invalid mesh or one with zero area.
absl::StatusOr<PointCloud3f> SampleSurface(const TriangleMesh& mesh, const SurfaceSamplingOptions& options);

// True when surface point p_W with face normal n_W can be seen from
// outside: a point just off the surface (1 cm along n_W) above the ground
// from which most of three rays (along n_W and tilted 40 degrees) first
// meet a surface from its front, or nothing. Points on faces hidden inside
// overlapping parts, or under the building, are not.
bool IsExteriorSurfacePoint(const Renderer& world, const Eigen::Vector3d& p_W, const Eigen::Vector3d& n_W);

// Viewpoints on a dome round `bounds`: a Fibonacci hemisphere of radius
// half the diagonal + 4 m about the centre, from 0.5 m above the bounds'
// bottom up.
std::vector<Eigen::Vector3d> OutsideViewpoints(const Bounds3d& bounds, int count);

// True when p_W (normal n_W) is seen unoccluded from one of `views`, at
// most 84 deg off its normal.
bool IsVisibleFromOutside(const Renderer& world, const Eigen::Vector3d& p_W, const Eigen::Vector3d& n_W,
                          const std::vector<Eigen::Vector3d>& views);

// SampleSurface restricted to the exterior (IsExteriorSurfacePoint and,
// with options.outside_views, IsVisibleFromOutside), with
// `world` rendering the scene that holds `target`. With a density the
// result has that density on the exterior surface; with a count, samples
// are drawn until `count` pass. Errors: those of SampleSurface;
// kFailedPrecondition when under 2% of the samples are exterior.
absl::StatusOr<PointCloud3f> SampleExteriorSurface(const Renderer& world, const TriangleMesh& target,
                                                   const SurfaceSamplingOptions& options);

}  // namespace predrecon::sim
