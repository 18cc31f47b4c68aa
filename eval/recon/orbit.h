// An ideal image set for the reconstruction's reference figures: rings of
// views around a scene's target (an ellipse at a fixed stand-off from its
// bounds, every view looking at the building's vertical axis), rendered
// with the simulator's colour camera and written as a mission dataset
// (images/*.png and colmap/ through client/colmap.h; no manifest.csv).
//
// Frames: world W (z up, metres); views are sim::LookAt poses.
#pragma once

#include <string>
#include <vector>

#include "absl/status/status.h"
#include "absl/status/statusor.h"
#include "sim/scene.h"
#include "eval/recon/dataset.h"

namespace predrecon::recon {

struct OrbitOptions {
  int width_px = 320;
  int height_px = 240;
  double hfov_rad = 80.0 * M_PI / 180.0;  // the capture camera's field of view (ARCHITECTURE.md)
  double vfov_rad = 60.0 * M_PI / 180.0;
  // Ellipse semi-axes: the target's half extents plus this stand-off.
  double standoff_m = 5.0;
  // Ring heights as fractions of the target's height (above its base).
  std::vector<double> ring_heights = {0.4, 1.5};
  int views_per_ring = 16;  // upper rings are turned by half a step
  // Where views look: the building's axis at this fraction of its height.
  double look_at_height = 0.5;
  int render_threads = 0;  // 0: hardware concurrency

  absl::Status Validate() const;
};

// Renders the orbit of `scene` into `folder` (created; existing images
// there are overwritten) and returns it as read back by LoadDataset.
// Errors: kInvalidArgument for bad options; those of rendering, writing and
// LoadDataset.
absl::StatusOr<Dataset> WriteOrbitDataset(const sim::Scene& scene, const OrbitOptions& options,
                                          const std::string& folder);

}  // namespace predrecon::recon
