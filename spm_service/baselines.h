// Geometric completion baselines for the SPM evaluation (issue 4): what a
// planner could guess about the unseen building without learning.
//
//  - MirrorCompletion: reflects the partial cloud about the best vertical
//    symmetry plane, then the result about the best plane orthogonal to it
//    (many buildings have two). A plane is scored by the reflected points
//    that land inside the input's bounding box, where the input would show
//    them if the building were symmetric: the share of those within about
//    `support_radius_m` of an input point. Candidates must add at least
//    `min_novelty` of new points (landing outside the box) and overlap the
//    box with at least `min_overlap`; without one, nothing is added.
//  - BoxCompletion: the minimum-area oriented rectangle of the footprint,
//    extruded from the lowest to the highest input point; its four walls and
//    roof are sampled uniformly by area.
// Both return M_P = input U the added points, world frame, metres.
//
// Thread-safety: pure functions.
#pragma once

#include <cstdint>

#include "core/geometry.h"

namespace predrecon::spm {

struct MirrorOptions {
  int angle_steps = 36;            // plane normal directions over [0, 180) degrees
  int offset_steps = 41;           // plane offsets across the input's extent along the normal
  int probe_points = 1024;         // input subsample used to score planes
  double support_radius_m = 0.3;   // a reflected point "agrees" within this of an input point
  double min_novelty = 0.1;        // a plane must add at least this fraction of new points
  double min_overlap = 0.15;       // ... and map at least this fraction back into the input's box
  uint64_t seed = 0;
};

// Errors: none; an empty input gives an empty cloud.
PointCloud3f MirrorCompletion(const PointCloud3f& input_m, const MirrorOptions& options = {});

struct BoxOptions {
  int samples = 8192;        // points sampled on the box (walls and roof)
  double angle_step_deg = 2.0;
  uint64_t seed = 0;
};

PointCloud3f BoxCompletion(const PointCloud3f& input_m, const BoxOptions& options = {});

}  // namespace predrecon::spm
