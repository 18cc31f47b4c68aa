// Integrates depth frames into a VoxelMap by ray casting (after OctoMap's
// insertPointCloud, with the same semantics): every voxel a ray passes
// before its end point gets one miss, every end-point voxel one hit, each
// voxel at most once per frame and a hit winning over a miss. Rays without
// a return (depth 0) and rays longer than max_ray_length_m carve free space
// up to max_ray_length_m and mark no hit. Rays are clipped to the map.
// One departure from OctoMap: a voxel a ray has ever ended in takes a miss
// only from a ray through its core (the central cube of half its side), so
// rays grazing past a surface that fills most of a voxel do not erase it.
// Hit voxels record the camera position as a viewpoint (distinct-viewpoint
// bookkeeping, VoxelMap::AddObservation).
//
// The free-space pass runs on several threads: a voxel is claimed for the
// frame by an atomic exchange of its stamp, so each voxel still gets exactly
// one update and the map is the same whatever the thread count.
//
// Thread-safety: one integration at a time per map.
#pragma once

#include <cstdint>
#include <memory>
#include <vector>

#include "absl/status/status.h"
#include "core/camera.h"
#include "core/voxel_map.h"

namespace predrecon {

struct DepthIntegratorOptions {
  // How a depth frame's free space is found. Both give the same map (see
  // depth_integrator_test.cc); the sweep is several times faster.
  enum class Method {
    // Per voxel of the view frustum: is there a pixel whose ray passes all the
    // way through it? Rays near the camera overlap heavily (a frame walks
    // ~40 M voxels but updates ~0.3 M), so asking once per voxel saves the
    // repeats. A max-pyramid over the ray lengths rejects what lies behind
    // surfaces at once.
    kFrustumSweep,
    // Per ray, a 3-D DDA walk (OctoMap's way): the plain reference.
    kRayWalk,
  };
  Method method = Method::kFrustumSweep;
  double max_ray_length_m = 10.5;  // the reference's ray length
  // Integrate every pixel_stride-th pixel along rows and columns (1 = all).
  int pixel_stride = 1;
  // Threads for the free-space pass; 0: one per core (at most 8). The result
  // does not depend on it.
  int num_threads = 0;
  absl::Status Validate() const;
};

// What one integration changed, for the ESDF and for callers that track
// the surface.
struct IntegrationResult {
  int64_t rays = 0;
  int64_t voxels_updated = 0;
  int64_t voxel_visits = 0;  // voxels the rays walked through (with repeats)
  std::vector<Eigen::Vector3i> newly_occupied;  // became occupied
  std::vector<Eigen::Vector3i> newly_freed;     // were occupied, are not any more
  double seconds = 0.0;        // the whole integration
  double hit_seconds = 0.0;    // end points and viewpoint bookkeeping
  double free_seconds = 0.0;   // free-space carving
};

class DepthIntegrator {
 public:
  explicit DepthIntegrator(DepthIntegratorOptions options = {});
  ~DepthIntegrator();
  DepthIntegrator(DepthIntegrator&&) noexcept;
  DepthIntegrator& operator=(DepthIntegrator&&) noexcept;

  // Integrates one frame. `frame.depth_m` must hold width * height values
  // (INVALID_ARGUMENT otherwise); non-finite or negative depths count as no return.
  absl::Status Integrate(const DepthFrame& frame, VoxelMap* map, IntegrationResult* result = nullptr);

  // The same for a point cloud in the world frame seen from `origin_m`
  // (OctoMap's insertPointCloud(cloud, origin, max_range)); always walks rays.
  absl::Status IntegratePoints(const std::vector<Eigen::Vector3f>& points_m, const Eigen::Vector3d& origin_m,
                               VoxelMap* map, IntegrationResult* result = nullptr);

 private:
  struct Sweep;  // per-pixel rays of a frame, for Method::kFrustumSweep
  struct FreeResult {  // what one thread of the free-space pass did
    int64_t updated = 0, occupied_delta = 0, steps = 0;
    std::vector<Eigen::Vector3i> freed;
  };
  void SweepFreeSpace(const Sweep& sweep, const Eigen::Vector3d& origin_m, int threads, VoxelMap* map, uint32_t now,
                      std::vector<FreeResult>* partial);
  absl::Status IntegrateRays(const Eigen::Vector3d& origin_m, VoxelMap* map, IntegrationResult* result,
                             const Sweep* sweep = nullptr);

  DepthIntegratorOptions options_;
  std::vector<Eigen::Vector3d> ends_;   // scratch: ray end points of the frame
  std::unique_ptr<Sweep> sweep_;        // scratch of the frustum sweep
  std::vector<uint8_t> end_is_hit_;
};

}  // namespace predrecon
