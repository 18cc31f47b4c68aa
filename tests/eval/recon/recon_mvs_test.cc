// Tests of eval/recon/mvs.h, dataset.h and orbit.h on an ideal orbit of
// box_house rendered with the simulator (320 x 240, 16 views on each of two
// rings), written and read back as a mission dataset through
// client/colmap.h (the malformed-dataset cases edit its COLMAP text and
// images): neighbour selection,
// a high F-score from all views, a lower one from 4, reduced resolution,
// and clear errors for missing or malformed datasets.
#include "eval/recon/mvs.h"

#include <unistd.h>

#include <chrono>
#include <cstdio>
#include <filesystem>
#include <fstream>

#include <gtest/gtest.h>

#include "client/colmap.h"
#include "core/point_cloud_io.h"
#include "sim/building_generator.h"
#include "sim/ground_truth.h"
#include "sim/renderer.h"
#include "eval/recon/dataset.h"
#include "eval/recon/metrics.h"
#include "eval/recon/orbit.h"

namespace predrecon::recon {
namespace {

namespace fs = std::filesystem;

constexpr int kPerRing = 16;

struct Orbit {
  std::string folder;
  std::vector<Eigen::Vector3f> truth_m;
  double height_m = 0;
};

// A folder of this test process's own: ctest runs each test as a process of
// its own, two at a time, and they must not rewrite each other's datasets.
std::string ProcessTempDir(const std::string& name) {
  return testing::TempDir() + "/" + name + "_" + std::to_string(getpid());
}

// Renders the orbit once per test process: box_house, 320 x 240, 16 views
// on each of two rings (at 0.4 and 1.5 building heights, on an ellipse 5 m
// off the bounds), written as a dataset through client/colmap.h.
const Orbit& TheOrbit() {
  static const Orbit* orbit = [] {
    auto* o = new Orbit;
    o->folder = ProcessTempDir("recon_orbit_box_house");
    fs::remove_all(o->folder);
    auto scene = sim::BuiltInScene("box_house");
    EXPECT_TRUE(scene.ok());
    OrbitOptions options;
    options.views_per_ring = kPerRing;
    options.render_threads = 2;
    auto written = WriteOrbitDataset(*scene, options, o->folder);
    EXPECT_TRUE(written.ok()) << written.status();
    o->height_m = scene->target_bounds.sizes().z();
    auto renderer = sim::Renderer::Create(*scene);
    EXPECT_TRUE(renderer.ok());
    sim::SurfaceSamplingOptions sampling;
    sampling.points_per_m2 = 400;
    sampling.seed = 1;
    auto truth = sim::SampleExteriorSurface(*renderer, scene->target, sampling);
    EXPECT_TRUE(truth.ok());
    o->truth_m = truth->points_m;
    return o;
  }();
  return *orbit;
}

absl::StatusOr<Dataset> LoadOrbit() { return LoadDataset(TheOrbit().folder); }

TEST(ReconMvsTest, OptionsValidate) {
  EXPECT_TRUE(MvsOptions().Validate().ok());
  EXPECT_TRUE(NeighbourOptions().Validate().ok());
  MvsOptions o;
  o.scale = 0;
  EXPECT_EQ(o.Validate().code(), absl::StatusCode::kInvalidArgument);
  o = MvsOptions();
  o.block_size = 4;
  EXPECT_EQ(o.Validate().code(), absl::StatusCode::kInvalidArgument);
  o = MvsOptions();
  o.min_consistent_views = 5;  // more than the 4 neighbours
  EXPECT_EQ(o.Validate().code(), absl::StatusCode::kInvalidArgument);
}

TEST(ReconMvsTest, ReadsTheDatasetThroughColmapText) {
  auto dataset = LoadOrbit();
  ASSERT_TRUE(dataset.ok()) << dataset.status();
  ASSERT_EQ(dataset->views.size(), 2u * kPerRing);
  EXPECT_EQ(dataset->views[0].camera.width_px, 320);
  EXPECT_EQ(dataset->views[0].name, "000001.png");
  EXPECT_NEAR(dataset->views[0].T_W_C.translation().head<2>().norm(), 8.1, 0.1);  // 3.1 m + 5 m stand-off
  auto model = client::ReadColmapText(TheOrbit().folder + "/colmap");
  ASSERT_TRUE(model.ok());
  EXPECT_TRUE(model->images[3].T_W_C().isApprox(dataset->views[3].T_W_C));
  const Dataset four = EvenlySpacedSubset(*dataset, 4);
  ASSERT_EQ(four.views.size(), 4u);
  EXPECT_EQ(four.views.front().image_id, 1u);
  EXPECT_EQ(four.views.back().image_id, 2u * kPerRing);
}

TEST(ReconMvsTest, NeighboursAreNearbyViewsInTheTriangulationBand) {
  auto dataset = LoadOrbit();
  ASSERT_TRUE(dataset.ok());
  const NeighbourOptions o;
  const std::vector<ViewNeighbours> n = SelectNeighbours(*dataset, o);
  ASSERT_EQ(n.size(), dataset->views.size());
  for (std::size_t i = 0; i < n.size(); ++i) {
    // The optical axes all pass through the look-at point on the building's axis.
    const Eigen::Vector3d look(0, 0, 0.5 * TheOrbit().height_m);
    EXPECT_NEAR(n[i].depth_estimate_m, (dataset->views[i].T_W_C.translation() - look).norm(), 0.3) << i;
    ASSERT_GE(n[i].neighbours.size(), 3u) << i;
    for (const Neighbour& nb : n[i].neighbours) {
      EXPECT_NE(nb.view, static_cast<int>(i));
      EXPECT_GE(nb.triangulation_angle_rad, o.min_triangulation_angle_rad);
      EXPECT_LE(nb.triangulation_angle_rad, o.max_triangulation_angle_rad);
      EXPECT_LT(nb.baseline_m, 6.5);  // adjacent views, not across the orbit
    }
  }
}

TEST(ReconMvsTest, DepthRangesComeFromTheMissionMapWhenThereIsOne) {
  const std::string folder = ProcessTempDir("recon_orbit_with_map");
  fs::remove_all(folder);
  fs::copy(TheOrbit().folder, folder, fs::copy_options::recursive);
  PointCloud3f map;
  map.points_m = TheOrbit().truth_m;  // stands in for the mission's map.ply
  ASSERT_TRUE(WritePly(folder + "/map.ply", map).ok());
  auto dataset = LoadDataset(folder);
  ASSERT_TRUE(dataset.ok());
  EXPECT_EQ(dataset->prior_points_m.size(), map.size());
  EXPECT_EQ(dataset->prior_path, folder + "/map.ply");
  const std::vector<ViewNeighbours> with = SelectNeighbours(*dataset);
  NeighbourOptions off;
  off.use_depth_prior = false;
  const std::vector<ViewNeighbours> without = SelectNeighbours(*dataset, off);
  for (std::size_t i = 0; i < with.size(); ++i) {
    EXPECT_GT(with[i].depth_near_m, 0.0) << i;
    EXPECT_LT(with[i].depth_near_m, with[i].depth_estimate_m);
    EXPECT_GT(with[i].depth_far_m, with[i].depth_estimate_m);
    EXPECT_EQ(without[i].depth_near_m, 0.0);
    // The walls are nearer than the building's axis, where the views' axes meet.
    EXPECT_LT(with[i].depth_estimate_m, without[i].depth_estimate_m) << i;
  }
}

double Score(const Dataset& dataset, const MvsOptions& options, MvsSummary* summary, double* seconds) {
  const auto t0 = std::chrono::steady_clock::now();
  auto cloud = RunMvs(dataset, options, summary);
  EXPECT_TRUE(cloud.ok()) << cloud.status();
  if (!cloud.ok()) return -1;
  *seconds = std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count();
  auto ev = EvaluateReconstruction(cloud->points_m, TheOrbit().truth_m);
  EXPECT_TRUE(ev.ok());
  std::printf("[ figures  ] %zu images at %dx%d: %zu points, precision %.3f recall %.3f F-score %.3f, "
              "MVS %.1f s, ICP %.3f m\n",
              dataset.views.size(), summary->width_px, summary->height_px, cloud->size(), ev->precision, ev->recall,
              ev->f_score, *seconds, ev->icp_translation_m);
  return ev->f_score;
}

TEST(ReconMvsTest, IdealOrbitReconstructsWellAndFourImagesDoWorse) {
  auto dataset = LoadOrbit();
  ASSERT_TRUE(dataset.ok());
  MvsOptions o;
  o.threads = 2;
  int calls = 0;
  o.progress = [&](const MvsProgress& p) {
    ++calls;
    EXPECT_LE(p.done, p.stage_total);
    EXPECT_EQ(p.overall_done, calls);
  };
  MvsSummary all;
  double seconds = 0;
  const double f_all = Score(*dataset, o, &all, &seconds);
  EXPECT_EQ(calls, 2 * 2 * kPerRing);  // two passes
  EXPECT_EQ(all.images, 2 * kPerRing);
  EXPECT_GT(all.pairs, 3 * 2 * kPerRing);
  EXPECT_GT(all.references_with_points, 2 * kPerRing - 2);
  EXPECT_GT(f_all, 0.8);

  o.progress = nullptr;
  MvsSummary few;
  const double f_few = Score(EvenlySpacedSubset(*dataset, 4), o, &few, &seconds);
  EXPECT_LT(f_few, f_all - 0.3);
}

TEST(ReconMvsTest, RunsAtReducedResolution) {
  auto dataset = LoadOrbit();
  ASSERT_TRUE(dataset.ok());
  MvsOptions o;
  o.threads = 2;
  o.scale = 0.5;
  MvsSummary s;
  double seconds = 0;
  const double f = Score(*dataset, o, &s, &seconds);
  EXPECT_EQ(s.width_px, 160);
  EXPECT_EQ(s.height_px, 120);
  EXPECT_DOUBLE_EQ(s.scale, 0.5);
  EXPECT_GT(f, 0.4);
}

TEST(ReconMvsTest, MissingOrMalformedDatasetsGiveClearErrors) {
  const std::string root = ProcessTempDir("recon_bad_datasets");
  fs::remove_all(root);
  fs::create_directories(root);
  EXPECT_EQ(LoadDataset(root + "/nope").status().code(), absl::StatusCode::kNotFound);
  fs::create_directories(root + "/no_colmap/images");
  auto no_colmap = LoadDataset(root + "/no_colmap");
  EXPECT_EQ(no_colmap.status().code(), absl::StatusCode::kNotFound);
  EXPECT_NE(no_colmap.status().message().find("colmap"), std::string::npos);

  // A copy of the orbit with a broken images.txt line, one with a missing
  // image, one with an image of the wrong size.
  const std::string good = TheOrbit().folder;
  for (const char* name : {"broken", "missing", "resized"}) fs::copy(good, root + "/" + name, fs::copy_options::recursive);
  {
    std::ofstream f(root + "/broken/colmap/images.txt", std::ios::app);
    f << "99 1 0 0 not-a-number 0 0 0 1 x.png\n\n";
  }
  auto broken = LoadDataset(root + "/broken");
  EXPECT_EQ(broken.status().code(), absl::StatusCode::kDataLoss);
  EXPECT_NE(broken.status().message().find("images.txt"), std::string::npos);

  fs::remove(root + "/missing/images/000005.png");
  auto missing = LoadDataset(root + "/missing");
  EXPECT_EQ(missing.status().code(), absl::StatusCode::kNotFound);
  EXPECT_NE(missing.status().message().find("000005.png"), std::string::npos);

  {
    // Make 000001.png a 1x1 picture: its size no longer matches cameras.txt.
    sim::ColorImage tiny;
    tiny.width_px = tiny.height_px = 1;
    tiny.rgb = {1, 2, 3};
    ASSERT_TRUE(sim::WritePng(root + "/resized/images/000001.png", tiny).ok());
  }
  auto resized = LoadDataset(root + "/resized");
  ASSERT_TRUE(resized.ok());
  MvsOptions o;
  o.threads = 1;
  auto cloud = RunMvs(*resized, o);
  EXPECT_EQ(cloud.status().code(), absl::StatusCode::kDataLoss);
  EXPECT_NE(cloud.status().message().find("000001.png"), std::string::npos);
}

}  // namespace
}  // namespace predrecon::recon
