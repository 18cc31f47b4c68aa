// Simulated cameras: depth and colour images of a Scene by ray casting on
// Embree 3, plus single-ray queries for tests, visibility and collisions.
//
// Frames: camera frame C as in core/camera.h (x right, y down, z forward,
// pixel centres at +0.5); `T_W_C` maps camera-frame points into the world
// frame W (z up, metres). Embree and OpenCV stay behind the pimpl.
#pragma once

#include <cstdint>
#include <memory>
#include <optional>
#include <string>
#include <vector>

#include <Eigen/Core>
#include <Eigen/Geometry>

#include "absl/status/status.h"
#include "absl/status/statusor.h"
#include "core/camera.h"
#include "core/file_io.h"
#include "core/image.h"
#include "core/image_io.h"
#include "sim/scene.h"

namespace predrecon::sim {

// The image type, PNG and atomic file writing live in core (core/image.h,
// core/image_io.h, core/file_io.h); these names keep the simulator's callers.
using predrecon::ColorImage;
using predrecon::WriteFileAtomically;
using predrecon::WritePng;

// Gaussian depth noise with standard deviation sigma_per_m2 * z^2 (metres,
// z the true depth), as a stereo / structured-light sensor has. Seeded per
// pixel from `seed`, so a frame is reproducible whatever the thread count.
struct DepthNoise {
  double sigma_per_m2 = 0.0;  // 0: no noise (e.g. 0.0015 for a RealSense-like sensor)
  uint64_t seed = 0;
};

struct RendererOptions {
  // Threads per render call; 0: std::thread::hardware_concurrency().
  int num_threads = 0;
  // Unit direction towards the sun (world frame), for Lambert shading.
  Eigen::Vector3d sun_direction_W = Eigen::Vector3d(0.45, -0.35, 0.82).normalized();
  double ambient = 0.38;  // light on surfaces facing away from the sun
  double diffuse = 0.72;  // added at normal incidence

  absl::Status Validate() const;
};

// What a ray hit.
struct RayHit {
  double distance_m = 0.0;  // along the unit direction, from the origin
  Eigen::Vector3d point_W = Eigen::Vector3d::Zero();
  Eigen::Vector3d normal_W = Eigen::Vector3d::Zero();  // unit face normal, outward for closed meshes
  uint16_t material_id = 0;
  bool is_ground = false;       // the ground quad rather than the target
  uint32_t triangle_index = 0;  // in scene.target (or scene.ground when is_ground)
  // True when the ray met the face from its back (normal_W . direction > 0).
  bool back_face = false;
};

class Renderer {
 public:
  // Builds the acceleration structure for the scene's target and ground
  // (both are copied; the scene may go away). Errors: kInvalidArgument for
  // an invalid mesh or options, kInternal when Embree fails.
  static absl::StatusOr<Renderer> Create(const Scene& scene, const RendererOptions& options = {});

  Renderer(Renderer&&) noexcept;
  Renderer& operator=(Renderer&&) noexcept;
  Renderer(const Renderer&) = delete;
  Renderer& operator=(const Renderer&) = delete;
  ~Renderer();

  // Depth image: per pixel, the z-depth (along the optical axis) of the
  // first surface through the pixel centre, or 0 where that surface lies
  // outside [camera.min_range_m, camera.max_range_m] in z-depth (a surface
  // nearer than min_range_m hides what is behind it, as on a real sensor),
  // or nothing is hit. Thread-safe. Errors: kInvalidArgument for a bad
  // camera (non-positive size or focal length, bad range) or pose.
  absl::StatusOr<DepthFrame> RenderDepth(const PinholeCamera& camera, const Eigen::Isometry3d& T_W_C,
                                         const DepthNoise& noise = {}) const;

  // Colour image: procedural, view-consistent textures per material (brick,
  // roof tiles, glazing, wood, stone, grass), Lambert + ambient light, a sky
  // gradient where nothing is hit. The camera's range does not clip colour.
  // Thread-safe. Errors as RenderDepth.
  absl::StatusOr<ColorImage> RenderColor(const PinholeCamera& camera, const Eigen::Isometry3d& T_W_C) const;

  // First surface along the ray from `origin_W` in `direction_W` (need not
  // be unit) within (0, max_range_m]; nullopt when none or when the input is
  // not finite / the direction is zero. Thread-safe.
  std::optional<RayHit> Raycast(const Eigen::Vector3d& origin_W, const Eigen::Vector3d& direction_W,
                                double max_range_m) const;

  const RendererOptions& options() const;

 private:
  struct Impl;
  explicit Renderer(std::unique_ptr<Impl> impl);
  std::unique_ptr<Impl> impl_;
};

// Writes a depth frame as a 16-bit grey PNG in millimetres (0: no depth;
// depths beyond 65.535 m are clamped). Errors as WritePng.
absl::Status WriteDepthPng(const std::string& path, const DepthFrame& frame);

}  // namespace predrecon::sim
