// The generalized hidden point removal operator (GHPR) of Katz and Tal,
// "On the visibility of point clouds" (ICCV 2015), which the paper applies to
// the predicted surface M_P (Section IV-B) to find the internal space S_I.
//
// GHPR decides which points of a cloud a viewpoint C sees without a surface:
// every point p (taken relative to C) is moved along its ray by a kernel,
// F(p) = p / |p| * f(|p|), with f decreasing, so that points far behind
// others along nearly the same direction end up inside the convex hull of
// the transformed cloud and C. The points on that hull are the visible ones.
// We use the exponential inversion f(d) = (d / d_max)^(-gamma) (gamma > 0;
// the paper's public implementation uses gamma = 0.0005 with a convex hull)
// and qhull's reentrant library for the hull.
//
// Because F keeps every direction, the hull's facets that do not touch C,
// taken with the original points, are a closed triangulation of the visible
// surface as seen from C (each ray from C inside the cloud's silhouette meets
// exactly one of them): `triangles` below. internal_space.h builds S_I from
// those surfaces.
//
// Thread-safety: a pure function; each call owns its qhull state.
#pragma once

#include <array>
#include <cstdint>
#include <vector>

#include <Eigen/Core>

#include "absl/status/status.h"
#include "absl/status/statusor.h"

namespace predrecon::planner {

struct GhprOptions {
  // Exponent of the exponential inversion kernel (dimensionless, > 0). The
  // transformation is scale-free: visibility depends only on distance
  // ratios and directions. Larger values hide more: a point d_b behind a
  // front point at d_f is hidden roughly when
  // gamma * ln(d_b / d_f) > (angular spacing of the front points)^2 / 8.
  // 0.0005 is the reference's value; at our densities (0.3-1.2 m spacing,
  // seen from 2 building radii) it lets clutter and far sides show through,
  // 0.03 starts hiding concave corners; 0.01 is between (docs/planner.md).
  double gamma = 0.01;
  // OK, or kInvalidArgument naming the violated constraint (gamma in (0, 1]).
  absl::Status Validate() const;
};

struct GhprResult {
  // Per input point: 1 when it lies on the hull of the transformed cloud
  // (visible from the viewpoint), else 0.
  std::vector<uint8_t> visible;
  int visible_count = 0;
  // The visible surface: hull facets not incident to the viewpoint, as
  // indices into the input points (triangles; all three vertices visible).
  std::vector<std::array<int32_t, 3>> triangles;
};

// GHPR of `points_W` (world frame, metres) from `viewpoint_W`. Points at
// the viewpoint itself (within 1 mm) count as hidden.
// Errors: kInvalidArgument for bad options or fewer than 4 points away from
// the viewpoint; kInternal when qhull fails (e.g. all points coplanar with
// the viewpoint), with qhull's message.
absl::StatusOr<GhprResult> Ghpr(const std::vector<Eigen::Vector3f>& points_W, const Eigen::Vector3d& viewpoint_W,
                                const GhprOptions& options = GhprOptions());

}  // namespace predrecon::planner
