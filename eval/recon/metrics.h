// Reconstruction quality as in Tanks and Temples (Knapitsch et al. 2017;
// the paper's Sec. V-C and Table I use it): align the reconstruction to the
// ground truth, resample both at a voxel step, and count
//   precision = share of reconstructed points within threshold of the truth,
//   recall    = share of ground-truth points within threshold of the reconstruction,
//   F-score   = 2 P R / (P + R),
// with the paper's 0.05 m resampling and 0.1 m threshold. The error per
// point is kept for pictures (error.ply, error.png).
//
// Alignment: the simulator's poses are exact, so the reconstruction starts
// in the truth's frame; a point-to-point ICP (bounded correspondence
// distance and iteration count; 0 iterations turns it off) refines it, as
// Tanks and Temples refines its registration. Cropping: as Tanks and
// Temples' crop volume, both clouds are cut to the truth's bounding box
// grown by a margin, and points below a height above the ground plane
// z = 0 are dropped from both (the truth holds the building only, the
// reconstruction also holds the ground it saw).
//
// Frame: world W, metres. Thread-safety: free functions on values.
#pragma once

#include <cmath>
#include <cstdint>
#include <string>
#include <vector>

#include <Eigen/Core>
#include <Eigen/Geometry>

#include "absl/status/status.h"
#include "absl/status/statusor.h"

namespace predrecon::recon {

struct MetricsOptions {
  double voxel_m = 0.05;      // resampling step of both clouds (0: no resampling)
  double threshold_m = 0.1;   // distance threshold of precision and recall
  // ICP refinement of the reconstruction onto the truth.
  int icp_iterations = 20;                  // 0: off (the poses are trusted as they are)
  double icp_max_correspondence_m = 0.2;    // pairs farther apart are ignored
  double icp_min_step_m = 1e-4;             // stop when an iteration moves points less than this
  int icp_max_points = 20000;               // the ICP fits an evenly strided subset of this size
  // An ICP result that moves the reconstruction further than this is
  // rejected (the poses stay as they are): with exact poses a large motion
  // means the ICP slid a partial reconstruction along the truth.
  double icp_max_translation_m = 0.3;
  double icp_max_rotation_rad = 3.0 * M_PI / 180.0;
  // Crop (both clouds): the truth's box grown by crop_margin_m on every side,
  // and nothing below crop_min_z_m. crop_margin_m < 0: no crop at all.
  double crop_margin_m = 0.5;
  double crop_min_z_m = 0.1;
  int threads = 0;  // for the nearest-neighbour queries; <= 0: hardware concurrency

  // OK, or kInvalidArgument naming the violated constraint.
  absl::Status Validate() const;
};

struct Evaluation {
  double precision = 0.0;  // [0, 1]
  double recall = 0.0;     // [0, 1]
  double f_score = 0.0;    // [0, 1]

  // The clouds compared: cropped, resampled, the reconstruction aligned, with
  // each point's distance to the other cloud (metres; +inf when it is empty).
  std::vector<Eigen::Vector3f> reconstruction_m;
  std::vector<float> reconstruction_error_m;
  std::vector<Eigen::Vector3f> truth_m;
  std::vector<float> truth_error_m;

  int64_t reconstruction_points_in = 0;  // before cropping and resampling
  int64_t reconstruction_points_cropped = 0;

  // The same scores before the ICP moved the reconstruction (equal to the
  // above when the ICP is off).
  double precision_unrefined = 0.0;
  double recall_unrefined = 0.0;
  double f_score_unrefined = 0.0;

  // The ICP's result: p_truth = T_truth_recon * p_recon.
  Eigen::Isometry3d T_truth_recon = Eigen::Isometry3d::Identity();
  int icp_iterations_run = 0;
  bool icp_rejected = false;  // it moved too far and was not applied
  double icp_translation_m = 0.0;
  double icp_rotation_rad = 0.0;
};

// Scores `reconstruction_m` against `truth_m`. An empty reconstruction (or
// one cropped away) scores 0 without error. Errors: kInvalidArgument for
// bad options or an empty truth (after cropping).
absl::StatusOr<Evaluation> EvaluateReconstruction(const std::vector<Eigen::Vector3f>& reconstruction_m,
                                                  const std::vector<Eigen::Vector3f>& truth_m,
                                                  const MetricsOptions& options = {});

// error.ply: the compared reconstruction coloured by its error (ErrorColor of
// error / threshold: blue on the truth, red at the threshold, dark red
// beyond). Errors: kUnavailable when the file cannot be written.
absl::Status WriteErrorPly(const std::string& path, const Evaluation& evaluation, double threshold_m);

// error.png: two panels, the reconstruction coloured by its distance to the
// truth (precision) and the truth coloured by its distance to the
// reconstruction (recall: dark red where nothing was reconstructed).
absl::Status WriteErrorPng(const std::string& path, const Evaluation& evaluation, double threshold_m,
                           int panel_px = 640);

}  // namespace predrecon::recon
