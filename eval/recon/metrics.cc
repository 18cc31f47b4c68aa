// Tanks-and-Temples precision, recall and F-score, with ICP refinement.
#include "eval/recon/metrics.h"

#include <algorithm>
#include <cmath>
#include <limits>

#include <Eigen/Geometry>

#include "absl/strings/str_cat.h"
#include "eval/recon/cloud.h"
#include "eval/recon/internal/nearest.h"

namespace predrecon::recon {
namespace {

using Points = std::vector<Eigen::Vector3f>;

// Distance from each of `query` to its nearest point of `tree` (+inf when the tree is empty).
std::vector<float> NearestDistances(const Points& query, const internal::NearestNeighbours& tree, int threads) {
  std::vector<float> d(query.size(), std::numeric_limits<float>::infinity());
  if (tree.size() == 0) return d;
  internal::ParallelFor(query.size(), threads, [&](std::size_t begin, std::size_t end) {
    int index;
    float d2;
    for (std::size_t i = begin; i < end; ++i) {
      if (tree.Nearest(query[i], &index, &d2)) d[i] = std::sqrt(d2);
    }
  });
  return d;
}

Points Crop(const Points& points, const Eigen::AlignedBox3f& box, double min_z_m) {
  Points out;
  out.reserve(points.size());
  for (const Eigen::Vector3f& p : points) {
    if (box.contains(p) && p.z() >= min_z_m) out.push_back(p);
  }
  return out;
}

double Share(const std::vector<float>& distances, double threshold_m) {
  if (distances.empty()) return 0.0;
  std::size_t n = 0;
  for (float d : distances) n += d < threshold_m;
  return static_cast<double>(n) / static_cast<double>(distances.size());
}

}  // namespace

absl::Status MetricsOptions::Validate() const {
  if (!(voxel_m >= 0.0) || !std::isfinite(voxel_m)) return absl::InvalidArgumentError("voxel_m must be >= 0");
  if (!(threshold_m > 0.0) || !std::isfinite(threshold_m)) {
    return absl::InvalidArgumentError("threshold_m must be positive");
  }
  if (icp_iterations < 0 || icp_iterations > 1000) {
    return absl::InvalidArgumentError("icp_iterations must be in [0, 1000]");
  }
  if (!(icp_max_correspondence_m > 0.0) || !std::isfinite(icp_max_correspondence_m)) {
    return absl::InvalidArgumentError("icp_max_correspondence_m must be positive");
  }
  if (!(icp_max_translation_m >= 0) || !(icp_max_rotation_rad >= 0)) {
    return absl::InvalidArgumentError("icp_max_translation_m and icp_max_rotation_rad must be >= 0");
  }
  if (icp_max_points < 3) return absl::InvalidArgumentError("icp_max_points must be >= 3");
  if (!(icp_min_step_m >= 0.0)) return absl::InvalidArgumentError("icp_min_step_m must be >= 0");
  if (!std::isfinite(crop_margin_m) || !std::isfinite(crop_min_z_m)) {
    return absl::InvalidArgumentError("crop_margin_m and crop_min_z_m must be finite");
  }
  return absl::OkStatus();
}

absl::StatusOr<Evaluation> EvaluateReconstruction(const Points& reconstruction_m, const Points& truth_m,
                                                  const MetricsOptions& options) {
  if (absl::Status s = options.Validate(); !s.ok()) return s;
  if (truth_m.empty()) return absl::InvalidArgumentError("the ground truth has no points");
  Evaluation ev;
  ev.reconstruction_points_in = static_cast<int64_t>(reconstruction_m.size());

  // Crop both clouds (the truth only by height: its box is the crop).
  Points truth = truth_m, recon = reconstruction_m;
  if (options.crop_margin_m >= 0.0) {
    Eigen::AlignedBox3f box;
    for (const Eigen::Vector3f& p : truth_m) box.extend(p);
    box.min() -= Eigen::Vector3f::Constant(static_cast<float>(options.crop_margin_m));
    box.max() += Eigen::Vector3f::Constant(static_cast<float>(options.crop_margin_m));
    truth = Crop(truth_m, box, options.crop_min_z_m);
    recon = Crop(reconstruction_m, box, options.crop_min_z_m);
    if (truth.empty()) {
      return absl::InvalidArgumentError(
          absl::StrCat("the ground truth has no points above crop_min_z_m = ", options.crop_min_z_m));
    }
  }
  ev.reconstruction_points_cropped = ev.reconstruction_points_in - static_cast<int64_t>(recon.size());
  if (options.voxel_m > 0.0) {
    truth = VoxelDownsample(truth, options.voxel_m);
    recon = VoxelDownsample(recon, options.voxel_m);
  }

  const internal::NearestNeighbours truth_tree(truth);
  auto f_score = [](double p, double r) { return p + r > 0 ? 2 * p * r / (p + r) : 0.0; };
  if (options.icp_iterations > 0) {
    const internal::NearestNeighbours recon_tree(recon);
    ev.precision_unrefined = Share(NearestDistances(recon, truth_tree, options.threads), options.threshold_m);
    ev.recall_unrefined = Share(NearestDistances(truth, recon_tree, options.threads), options.threshold_m);
    ev.f_score_unrefined = f_score(ev.precision_unrefined, ev.recall_unrefined);
  }
  // ICP, point to point (Besl and McKay), closed-form rigid step (Umeyama).
  Eigen::Isometry3d T = Eigen::Isometry3d::Identity();
  Points sample;  // what the ICP fits: an evenly strided subset of the reconstruction
  {
    const std::size_t stride =
        std::max<std::size_t>(1, (recon.size() + options.icp_max_points - 1) / options.icp_max_points);
    for (std::size_t i = 0; i < recon.size(); i += stride) sample.push_back(recon[i]);
  }
  for (int it = 0; it < options.icp_iterations && sample.size() >= 3; ++it) {
    std::vector<int> nearest(sample.size(), -1);
    const double max_d2 = options.icp_max_correspondence_m * options.icp_max_correspondence_m;
    internal::ParallelFor(sample.size(), options.threads, [&](std::size_t begin, std::size_t end) {
      int index;
      float d2;
      for (std::size_t i = begin; i < end; ++i) {
        if (truth_tree.Nearest(sample[i], &index, &d2) && d2 <= max_d2) nearest[i] = index;
      }
    });
    std::size_t pairs = 0;
    for (int n : nearest) pairs += n >= 0;
    if (pairs < 3) break;
    Eigen::Matrix3Xd src(3, pairs), dst(3, pairs);
    std::size_t k = 0;
    for (std::size_t i = 0; i < sample.size(); ++i) {
      if (nearest[i] < 0) continue;
      src.col(k) = sample[i].cast<double>();
      dst.col(k) = truth[nearest[i]].cast<double>();
      ++k;
    }
    const Eigen::Isometry3d step(Eigen::Matrix4d(Eigen::umeyama(src, dst, false)));
    double moved = 0.0;
    for (Eigen::Vector3f& p : sample) {
      const Eigen::Vector3d q = step * p.cast<double>();
      moved += (q - p.cast<double>()).norm();
      p = q.cast<float>();
    }
    T = step * T;
    ev.icp_iterations_run = it + 1;
    if (moved / static_cast<double>(sample.size()) < options.icp_min_step_m) break;
  }
  ev.icp_translation_m = T.translation().norm();
  ev.icp_rotation_rad = Eigen::AngleAxisd(T.linear()).angle();
  if (ev.icp_translation_m > options.icp_max_translation_m || ev.icp_rotation_rad > options.icp_max_rotation_rad) {
    ev.icp_rejected = true;
    T = Eigen::Isometry3d::Identity();
  }
  if (ev.icp_iterations_run > 0 && !ev.icp_rejected) {
    for (Eigen::Vector3f& p : recon) p = (T * p.cast<double>()).cast<float>();
  }
  ev.T_truth_recon = T;

  ev.reconstruction_error_m = NearestDistances(recon, truth_tree, options.threads);
  const internal::NearestNeighbours recon_tree(recon);
  ev.truth_error_m = NearestDistances(truth, recon_tree, options.threads);
  ev.precision = Share(ev.reconstruction_error_m, options.threshold_m);
  ev.recall = Share(ev.truth_error_m, options.threshold_m);
  ev.f_score = f_score(ev.precision, ev.recall);
  if (options.icp_iterations == 0) {
    ev.precision_unrefined = ev.precision;
    ev.recall_unrefined = ev.recall;
    ev.f_score_unrefined = ev.f_score;
  }
  ev.reconstruction_m = std::move(recon);
  ev.truth_m = std::move(truth);
  return ev;
}

namespace {

ColoredCloud ColoredByError(const Points& points, const std::vector<float>& error_m, double threshold_m) {
  ColoredCloud c;
  c.points_m = points;
  c.colors.reserve(points.size());
  for (float e : error_m) c.colors.push_back(ErrorColor(e / threshold_m));
  return c;
}

}  // namespace

absl::Status WriteErrorPly(const std::string& path, const Evaluation& evaluation, double threshold_m) {
  return WriteColoredPly(path, ColoredByError(evaluation.reconstruction_m, evaluation.reconstruction_error_m,
                                              threshold_m));
}

absl::Status WriteErrorPng(const std::string& path, const Evaluation& evaluation, double threshold_m, int panel_px) {
  const ColoredCloud precision =
      ColoredByError(evaluation.reconstruction_m, evaluation.reconstruction_error_m, threshold_m);
  const ColoredCloud recall = ColoredByError(evaluation.truth_m, evaluation.truth_error_m, threshold_m);
  Eigen::AlignedBox3f box;
  for (const Eigen::Vector3f& p : evaluation.truth_m) box.extend(p);
  if (box.isEmpty()) box.extend(Eigen::Vector3f::Zero());
  return WriteSplatPng(path, {&precision, &recall}, box.min(), box.max(), panel_px);
}

}  // namespace predrecon::recon
