// Pictures of a flight over the simulator's true scene: the executed path
// drawn over renders from the top, the side and obliquely, and the
// ground-truth coverage coloured on the building. OpenCV draws; the
// simulator renders.
//
// Frames: world W, metres.
#pragma once

#include <string>
#include <vector>

#include <Eigen/Core>

#include "absl/status/status.h"
#include "eval/coverage.h"
#include "eval/options.h"
#include "sim/renderer.h"
#include "sim/scene.h"

namespace predrecon::eval {

// path_top.png, path_side.png, path_oblique.png in `folder`: the scene
// rendered from overview poses that frame the building and the path, the path
// drawn on it (bright where visible, dim where the building hides it; blue at
// the start to red at the end), the capture positions as white dots, the start and
// end marked, and `caption` written in a corner.
absl::Status WritePathPictures(const sim::Renderer& renderer, const sim::Scene& scene,
                               const std::vector<Eigen::Vector3d>& path_m,
                               const std::vector<Eigen::Vector3d>& captures_m, const std::string& caption,
                               const std::string& folder, const PictureOptions& options = {});

// coverage_top.png, coverage_front.png, coverage_back.png in `folder`: the
// building rendered (desaturated) with every visible ground-truth sample
// drawn green when covered and red when not.
absl::Status WriteCoveragePictures(const sim::Renderer& renderer, const sim::Scene& scene,
                                   const CoverageEvaluator& coverage, const std::string& caption,
                                   const std::string& folder, const PictureOptions& options = {});

}  // namespace predrecon::eval
