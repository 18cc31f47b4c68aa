// Scores of a completed cloud on the part of the building its input did not
// show (issue 13, item 3): what the planner needs from a prediction is the
// unseen surface, so the whole-cloud Chamfer distance and F-score, which
// reward copying the input, are not enough.
//
// The unseen truth is the ground truth farther than `seen_distance_m` from
// every input point; what a method added is its completed points farther
// than that from every input point. Recall: the share of the unseen truth
// within `threshold_m` of an added point; precision: the share of the added
// points within `threshold_m` of a truth point; F their harmonic mean. The
// input alone adds nothing and scores 0; a perfect completion (input plus
// truth) scores 100 %. Scale error: |s(completed) - s(truth)| / s(truth),
// s the largest per-axis half-extent about the input's centroid (the scale
// header's s_t, Eq. 2), taken as the 99th percentile of the points' largest
// per-axis offsets so that a few stray points do not set it.
//
// Frames and units: one frame for all three clouds, metres.
// Thread-safety: pure functions.
#pragma once

#include <vector>

#include <Eigen/Core>

namespace predrecon::spm {

struct UnseenPartOptions {
  double seen_distance_m = 0.2;
  double threshold_m = 0.2;
};

struct UnseenPartScore {
  int unseen_truth = 0;  // truth points farther than seen_distance_m from the input
  int added = 0;         // completed points farther than seen_distance_m from the input
  double recall = 0.0, precision = 0.0, f_score = 0.0;  // shares in [0, 1]; 0 with nothing to score
};

UnseenPartScore ScoreUnseenPart(const std::vector<Eigen::Vector3f>& input,
                                const std::vector<Eigen::Vector3f>& completed,
                                const std::vector<Eigen::Vector3f>& truth, const UnseenPartOptions& options = {});

// |s(completed) - s(truth)| / s(truth); 0 when the truth has no extent.
// quantile 1: the largest offsets themselves.
double ScaleError(const std::vector<Eigen::Vector3f>& input, const std::vector<Eigen::Vector3f>& completed,
                  const std::vector<Eigen::Vector3f>& truth, double quantile = 0.99);

}  // namespace predrecon::spm
