// predrecon-eval-recon: how good a reconstruction a mission's images give
// (issue 7). Dense MVS on the CPU with the known poses (eval/recon/mvs.h),
// then the Tanks-and-Temples scores against the simulator's ground truth
// (eval/recon/metrics.h: 0.05 m resampling, 0.1 m threshold, as the paper).
//
//   predrecon-eval-recon --dataset=out/palace/dataset --scene=palace --out=out/palace/recon
//                        [--threads=2] [--scale=0.5] [--max_images=120]
//   predrecon-eval-recon --dataset=DIR --mesh=building.obj --out=DIR
//   predrecon-eval-recon --orbit --scene=box_house --dataset=out/orbit_box --out=out/orbit_box/recon
//                        (renders an ideal orbit dataset first: the reference figures of docs/reconstruction.md)
//
// Writes to --out: recon.ply (the fused cloud, coloured from the images),
// error.ply (the compared reconstruction coloured by its distance to the
// truth), error.png (that, and the truth coloured by its distance to the
// reconstruction) and metrics.json; prints the figures.
//
// Exit status: 0 on success, 1 on an error (missing or malformed dataset,
// unknown scene, unwritable output), 2 on bad usage.
#include <algorithm>
#include <chrono>
#include <cmath>
#include <cstdio>
#include <filesystem>
#include <fstream>
#include <iostream>
#include <string>
#include <thread>

#include "absl/flags/flag.h"
#include "absl/strings/match.h"
#include "absl/strings/str_format.h"
#include "core/cli.h"
#include "sim/building_generator.h"
#include "sim/ground_truth.h"
#include "sim/renderer.h"
#include "sim/scene.h"
#include "eval/recon/cloud.h"
#include "eval/recon/dataset.h"
#include "eval/recon/metrics.h"
#include "eval/recon/mvs.h"
#include "eval/recon/orbit.h"
#include "eval/recon/report_json.h"

ABSL_FLAG(std::string, dataset, "", "mission dataset folder (images/, colmap/; predrecon-fly writes it)");
ABSL_FLAG(std::string, scene, "", "ground truth: built-in scene (palace, village_house, box_house) or seed:N (a procedural building)");
ABSL_FLAG(std::string, mesh, "", "ground truth: an .obj / .ply building mesh (placed on the ground as predrecon-fly does)");
ABSL_FLAG(std::string, out, "", "output folder (created)");
ABSL_FLAG(std::string, report, "",
          "a mission's report.json: the scores go into it as \"reconstruction\" (replacing earlier ones)");
ABSL_FLAG(int, threads, 0, "worker threads (0: all cores)");
ABSL_FLAG(double, scale, 1.0, "image scale for matching, in (0.05, 1] (0.5: half width and height)");
ABSL_FLAG(int, max_images, 0, "use at most this many images, evenly spaced (0: all)");
ABSL_FLAG(bool, depth_prior, true, "take per-image depth ranges from the dataset's map.ply when it has one");
ABSL_FLAG(int, neighbours, 4, "stereo pairs per reference image");
ABSL_FLAG(int, min_pair_support, 1, "pairs that must agree on a pixel in a reference's own depth map");
ABSL_FLAG(int, min_consistent_views, 2, "other views' depth maps that must confirm a depth (geometric consistency)");
ABSL_FLAG(double, depth_tolerance, 0.01, "relative depth agreement of the consistency filter");
ABSL_FLAG(int, edge_px, 0, "drop depths within this many pixels of a silhouette or depth jump (0: off)");
ABSL_FLAG(double, edge_jump, 0.03, "relative depth change per pixel that counts as a jump");
ABSL_FLAG(int, block_size, 3, "StereoSGBM block size (odd)");
ABSL_FLAG(int, uniqueness_ratio, 10, "StereoSGBM uniqueness ratio, percent");
ABSL_FLAG(double, voxel_m, 0.05, "resampling step of both clouds for the scores, metres");
ABSL_FLAG(double, threshold_m, 0.1, "distance threshold of precision and recall, metres");
ABSL_FLAG(int, icp_iterations, 20, "ICP refinement iterations (0: trust the poses as they are)");
ABSL_FLAG(double, icp_max_distance_m, 0.2, "ICP's largest correspondence distance, metres");
ABSL_FLAG(bool, orbit, false,
          "first render an ideal orbit of the ground-truth scene into --dataset (eval/recon/orbit.h), then score it");
ABSL_FLAG(int, orbit_width, 320, "--orbit: image width, pixels (80 x 60 degree field of view)");
ABSL_FLAG(int, orbit_height, 240, "--orbit: image height, pixels");
ABSL_FLAG(int, orbit_views, 16, "--orbit: views per ring (two rings, at 0.4 and 1.5 building heights)");
ABSL_FLAG(double, orbit_standoff_m, 5.0, "--orbit: distance of the ellipse from the building's bounds, metres");
ABSL_FLAG(double, gt_density, 400, "ground-truth samples per square metre of exterior surface");

namespace {

namespace recon = predrecon::recon;
namespace sim = predrecon::sim;
using Clock = std::chrono::steady_clock;

int Fail(const absl::Status& status) {
  std::cerr << "predrecon-eval-recon: " << status << "\n";
  return 1;
}

int Usage(const std::string& message) {
  std::cerr << "predrecon-eval-recon: " << message << " (see --help)\n";
  return 2;
}

double Since(Clock::time_point t) { return std::chrono::duration<double>(Clock::now() - t).count(); }

absl::StatusOr<sim::Scene> LoadTruthScene() {
  const std::string mesh = absl::GetFlag(FLAGS_mesh);
  if (!mesh.empty()) {
    sim::SceneOptions options;
    options.place_on_ground = true;  // as predrecon-fly loads a mesh
    return sim::LoadSceneFromFile(mesh, options);
  }
  return sim::LoadNamedScene(absl::GetFlag(FLAGS_scene));  // built-in, seed:N or a mesh path
}

}  // namespace

int main(int argc, char** argv) {
  predrecon::ParseCommandLine(argc, argv,
                              "Scores a mission's images: dense MVS with the known poses, then precision, recall "
                              "and F-score against the ground truth.\n"
                              "  predrecon-eval-recon --dataset=DIR --scene=palace --out=DIR [--scale=0.5]",
                              "tools/eval_recon_main.cc");
  const std::string dataset_dir = absl::GetFlag(FLAGS_dataset), out = absl::GetFlag(FLAGS_out);
  if (dataset_dir.empty()) return Usage("--dataset is required");
  if (out.empty()) return Usage("--out is required");
  if (absl::GetFlag(FLAGS_scene).empty() == absl::GetFlag(FLAGS_mesh).empty()) {
    return Usage("give exactly one of --scene and --mesh for the ground truth");
  }
  const Clock::time_point start = Clock::now();

  recon::MvsOptions mvs;
  mvs.scale = absl::GetFlag(FLAGS_scale);
  mvs.threads = absl::GetFlag(FLAGS_threads);
  mvs.neighbours.max_neighbours = absl::GetFlag(FLAGS_neighbours);
  mvs.neighbours.use_depth_prior = absl::GetFlag(FLAGS_depth_prior);
  mvs.min_pair_support = absl::GetFlag(FLAGS_min_pair_support);
  mvs.min_consistent_views = absl::GetFlag(FLAGS_min_consistent_views);
  mvs.depth_tolerance = absl::GetFlag(FLAGS_depth_tolerance);
  mvs.edge_px = absl::GetFlag(FLAGS_edge_px);
  mvs.block_size = absl::GetFlag(FLAGS_block_size);
  mvs.uniqueness_ratio = absl::GetFlag(FLAGS_uniqueness_ratio);
  mvs.edge_jump = absl::GetFlag(FLAGS_edge_jump);
  recon::MetricsOptions metrics;
  metrics.voxel_m = absl::GetFlag(FLAGS_voxel_m);
  metrics.threshold_m = absl::GetFlag(FLAGS_threshold_m);
  metrics.icp_iterations = absl::GetFlag(FLAGS_icp_iterations);
  metrics.icp_max_correspondence_m = absl::GetFlag(FLAGS_icp_max_distance_m);
  metrics.threads = mvs.threads;
  if (absl::Status s = mvs.Validate(); !s.ok()) return Usage(std::string(s.message()));
  if (absl::Status s = metrics.Validate(); !s.ok()) return Usage(std::string(s.message()));
  const double gt_density = absl::GetFlag(FLAGS_gt_density);
  if (!(gt_density > 0 && gt_density <= 1e5)) return Usage("--gt_density must be in (0, 100000]");

  absl::StatusOr<sim::Scene> scene = LoadTruthScene();
  if (!scene.ok()) return Fail(scene.status());
  if (absl::GetFlag(FLAGS_orbit)) {
    if (std::filesystem::exists(dataset_dir + "/manifest.csv")) {
      return Usage("--orbit would overwrite the images of the mission dataset in " + dataset_dir +
                   "; give an orbit folder of its own");
    }
    recon::OrbitOptions orbit;
    orbit.width_px = absl::GetFlag(FLAGS_orbit_width);
    orbit.height_px = absl::GetFlag(FLAGS_orbit_height);
    orbit.views_per_ring = absl::GetFlag(FLAGS_orbit_views);
    orbit.standoff_m = absl::GetFlag(FLAGS_orbit_standoff_m);
    orbit.render_threads = mvs.threads;
    if (absl::Status s = orbit.Validate(); !s.ok()) return Usage(std::string(s.message()));
    const Clock::time_point t = Clock::now();
    absl::StatusOr<recon::Dataset> written = recon::WriteOrbitDataset(*scene, orbit, dataset_dir);
    if (!written.ok()) return Fail(written.status());
    std::printf("rendered an ideal orbit of %s into %s: %zu views at %dx%d in %.1f s\n", scene->name.c_str(),
                dataset_dir.c_str(), written->views.size(), orbit.width_px, orbit.height_px, Since(t));
  }
  absl::StatusOr<recon::Dataset> loaded = recon::LoadDataset(dataset_dir);
  if (!loaded.ok()) return Fail(loaded.status());
  const recon::Dataset dataset = recon::EvenlySpacedSubset(*loaded, absl::GetFlag(FLAGS_max_images));
  std::error_code ec;
  std::filesystem::create_directories(out, ec);
  if (ec) return Fail(absl::UnavailableError("cannot create " + out + ": " + ec.message()));

  const predrecon::PinholeCamera& cam = dataset.views.front().camera;
  const int width = static_cast<int>(std::lround(cam.width_px * mvs.scale));
  const int height = static_cast<int>(std::lround(cam.height_px * mvs.scale));
  std::printf("dataset %s: %zu of %zu images, %dx%d\n", dataset_dir.c_str(), dataset.views.size(),
              loaded->views.size(), cam.width_px, cam.height_px);
  if (mvs.scale < 1.0) {
    std::printf("REDUCED RESOLUTION: matching at scale %.3g, %dx%d of %dx%d (figures are for this resolution)\n",
                mvs.scale, width, height, cam.width_px, cam.height_px);
  }
  {
    // What the neighbour selection found (depth estimates, pairs per reference).
    const std::vector<recon::ViewNeighbours> nb = recon::SelectNeighbours(dataset, mvs.neighbours);
    std::vector<double> depth, angle;
    int with_pairs = 0;
    for (const recon::ViewNeighbours& v : nb) {
      depth.push_back(v.depth_estimate_m);
      with_pairs += static_cast<int>(v.neighbours.size()) >= mvs.min_consistent_views;
      for (const recon::Neighbour& n : v.neighbours) angle.push_back(n.triangulation_angle_rad * 180.0 / M_PI);
    }
    auto median = [](std::vector<double> v) {
      if (v.empty()) return 0.0;
      std::nth_element(v.begin(), v.begin() + v.size() / 2, v.end());
      return v[v.size() / 2];
    };
    if (!dataset.prior_path.empty() && mvs.neighbours.use_depth_prior) {
      std::printf("depth ranges from the mission's map %s (%zu points)\n", dataset.prior_path.c_str(),
                  dataset.prior_points_m.size());
    } else {
      std::printf("depth ranges from the camera geometry (no map.ply%s)\n",
                  dataset.prior_path.empty() ? "" : " used: --depth_prior=false");
    }
    std::printf("neighbours: %d of %zu references have >= %d, median depth estimate %.2f m, median triangulation "
                "angle %.1f deg\n",
                with_pairs, nb.size(), mvs.min_consistent_views, median(depth), median(angle));
  }
  std::fflush(stdout);

  // Progress: count, rate, ETA, about every 5 % or 10 s.
  const Clock::time_point mvs_start = Clock::now();
  double last_report_s = -1e9;
  int last_done = 0;
  mvs.progress = [&](const recon::MvsProgress& p) {
    const double t = Since(mvs_start);
    const bool stage_end = p.done == p.stage_total;
    if (!stage_end && p.overall_done - last_done < std::max(1, p.overall_total / 20) && t - last_report_s < 10.0) {
      return;
    }
    last_report_s = t;
    last_done = p.overall_done;
    const double rate = p.overall_done / std::max(t, 1e-9);
    std::fprintf(stderr, "mvs: %s %d/%d references  %.2f/s  elapsed %.0f s  ETA %.0f s\n", p.stage_name, p.done,
                 p.stage_total, rate, t, (p.overall_total - p.overall_done) / std::max(rate, 1e-9));
  };
  recon::MvsSummary summary;
  absl::StatusOr<recon::ColoredCloud> cloud = recon::RunMvs(dataset, mvs, &summary);
  if (!cloud.ok()) return Fail(cloud.status());
  const double mvs_seconds = Since(mvs_start);
  if (absl::Status s = recon::WriteColoredPly(out + "/recon.ply", *cloud); !s.ok()) return Fail(s);

  const Clock::time_point gt_start = Clock::now();
  absl::StatusOr<sim::Renderer> renderer = sim::Renderer::Create(*scene);
  if (!renderer.ok()) return Fail(renderer.status());
  sim::SurfaceSamplingOptions sampling;
  sampling.points_per_m2 = gt_density;
  sampling.seed = 1;
  absl::StatusOr<predrecon::PointCloud3f> truth = sim::SampleExteriorSurface(*renderer, scene->target, sampling);
  if (!truth.ok()) return Fail(truth.status());
  const double gt_seconds = Since(gt_start);

  const Clock::time_point metrics_start = Clock::now();
  absl::StatusOr<recon::Evaluation> ev = recon::EvaluateReconstruction(cloud->points_m, truth->points_m, metrics);
  if (!ev.ok()) return Fail(ev.status());
  if (absl::Status s = recon::WriteErrorPly(out + "/error.ply", *ev, metrics.threshold_m); !s.ok()) return Fail(s);
  if (absl::Status s = recon::WriteErrorPng(out + "/error.png", *ev, metrics.threshold_m); !s.ok()) return Fail(s);
  const double metrics_seconds = Since(metrics_start);
  const double seconds = Since(start);

  const std::string scene_name = absl::GetFlag(FLAGS_mesh).empty() ? absl::GetFlag(FLAGS_scene) : absl::GetFlag(FLAGS_mesh);
  const std::string json = absl::StrFormat(
      "{\n"
      "  \"dataset\": \"%s\",\n  \"ground_truth\": \"%s\",\n"
      "  \"precision\": %.6f,\n  \"recall\": %.6f,\n  \"f_score\": %.6f,\n"
      "  \"points\": %d,\n  \"images\": %d,\n  \"images_in_dataset\": %d,\n  \"seconds\": %.3f,\n"
      "  \"threshold_m\": %g,\n  \"voxel_m\": %g,\n"
      "  \"scale\": %g,\n  \"reduced_resolution\": %s,\n  \"width_px\": %d,\n  \"height_px\": %d,\n"
      "  \"threads\": %d,\n  \"pairs\": %d,\n  \"references_with_points\": %d,\n"
      "  \"depth_samples\": %d,\n  \"fused_points\": %d,\n  \"outliers_removed\": %d,\n"
      "  \"compared_points\": %d,\n  \"truth_points\": %d,\n  \"cropped_points\": %d,\n"
      "  \"precision_before_icp\": %.6f,\n  \"recall_before_icp\": %.6f,\n  \"f_score_before_icp\": %.6f,\n"
      "  \"icp_rejected\": %s,\n"
      "  \"icp_iterations\": %d,\n  \"icp_translation_m\": %.6f,\n  \"icp_rotation_deg\": %.6f,\n"
      "  \"depth_map_seconds\": %.3f,\n  \"fusion_seconds\": %.3f,\n  \"outlier_seconds\": %.3f,\n"
      "  \"mvs_seconds\": %.3f,\n  \"ground_truth_seconds\": %.3f,\n  \"metrics_seconds\": %.3f\n"
      "}\n",
      dataset_dir, scene_name, ev->precision, ev->recall, ev->f_score, cloud->size(), summary.images,
      loaded->views.size(), seconds, metrics.threshold_m, metrics.voxel_m, mvs.scale,
      mvs.scale < 1.0 ? "true" : "false", width, height,
      mvs.threads > 0 ? mvs.threads : static_cast<int>(std::thread::hardware_concurrency()), summary.pairs,
      summary.references_with_points, summary.depth_samples, summary.fused_points, summary.outliers_removed,
      ev->reconstruction_m.size(), ev->truth_m.size(), ev->reconstruction_points_cropped, ev->precision_unrefined, ev->recall_unrefined,
      ev->f_score_unrefined, ev->icp_rejected ? "true" : "false", ev->icp_iterations_run,
      ev->icp_translation_m, ev->icp_rotation_rad * 180.0 / M_PI, summary.depth_seconds, summary.fusion_seconds,
      summary.outlier_seconds, mvs_seconds, gt_seconds, metrics_seconds);
  {
    std::ofstream file(out + "/metrics.json");
    file << json;
    if (!file) return Fail(absl::UnavailableError("cannot write " + out + "/metrics.json"));
  }
  if (const std::string report = absl::GetFlag(FLAGS_report); !report.empty()) {
    auto metrics_object = recon::ReadJsonObject(out + "/metrics.json");
    if (!metrics_object.ok()) return Fail(metrics_object.status());
    (*metrics_object->mutable_fields())["metrics_file"].set_string_value(out + "/metrics.json");
    if (absl::Status s = recon::MergeIntoJsonFile(report, "reconstruction", *metrics_object); !s.ok()) return Fail(s);
    std::printf("added the scores to %s\n", report.c_str());
  }
  std::printf("precision %.1f %%  recall %.1f %%  F-score %.1f %%  (threshold %.3g m, voxel %.3g m)\n",
              100 * ev->precision, 100 * ev->recall, 100 * ev->f_score, metrics.threshold_m, metrics.voxel_m);
  if (ev->icp_rejected) {
    std::printf("ICP rejected: it moved the reconstruction %.3f m / %.2f deg (more than the bounds); poses kept\n",
                ev->icp_translation_m, ev->icp_rotation_rad * 180.0 / M_PI);
  } else if (ev->icp_iterations_run > 0) {
    std::printf("before the ICP (poses as they are): precision %.1f %%  recall %.1f %%  F-score %.1f %%\n",
                100 * ev->precision_unrefined, 100 * ev->recall_unrefined, 100 * ev->f_score_unrefined);
  }
  std::printf("points %zu (fused %lld, outliers removed %lld), images %d, pairs %d, ICP moved %.3f m / %.3f deg\n",
              cloud->size(), static_cast<long long>(summary.fused_points),
              static_cast<long long>(summary.outliers_removed), summary.images, summary.pairs, ev->icp_translation_m,
              ev->icp_rotation_rad * 180.0 / M_PI);
  std::printf("seconds %.1f (mvs %.1f = depth maps %.1f + fusion %.1f + outliers %.1f; ground truth %.1f, metrics %.1f)%s\n",
              seconds, mvs_seconds, summary.depth_seconds, summary.fusion_seconds, summary.outlier_seconds, gt_seconds,
              metrics_seconds, mvs.scale < 1.0 ? absl::StrFormat("  [scale %.3g]", mvs.scale).c_str() : "");
  std::printf("wrote %s/{recon.ply,error.ply,error.png,metrics.json}\n", out.c_str());
  return 0;
}
