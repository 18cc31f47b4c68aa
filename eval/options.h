// The evaluation's options, apart from the code that needs the simulator: a
// mission's options carry them (client/mission.h) without including it.
#pragma once

#include <cmath>
#include <cstdint>

#include "absl/status/status.h"

namespace predrecon::eval {

// How the coverage of a mission's images is measured (eval/coverage.h).
struct CoverageOptions {
  double points_per_m2 = 10.0;  // ground-truth sample density on the exterior surface
  uint64_t seed = 1;
  int min_views = 2;
  double min_triangulation_angle_rad = 5.0 * M_PI / 180.0;
  double max_incidence_angle_rad = 75.0 * M_PI / 180.0;
  // Depth range of a usable observation; max_range_m <= 0 takes the capture
  // camera's max_range_m.
  double min_range_m = 0.25;
  double max_range_m = 0.0;
  double occlusion_tolerance_m = 0.05;
  // Directions kept per sample to test the triangulation angle against.
  int max_directions = 16;

  absl::Status Validate() const;
};

// The pictures of a flight over the true scene (eval/pictures.h).
struct PictureOptions {
  int width_px = 1280;
  int height_px = 960;
  double hfov_rad = 70.0 * M_PI / 180.0;
};

}  // namespace predrecon::eval
