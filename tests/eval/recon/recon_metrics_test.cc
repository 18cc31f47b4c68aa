// Tests of eval/recon/metrics.h and cloud.h: a ground truth against itself
// scores 100 %, a shifted copy about 0 % (ICP off) and 100 % again when the
// ICP may reach it; empty and partial clouds; cropping of the ground;
// resampling, outlier removal and the files.
#include "eval/recon/metrics.h"

#include <cstdio>
#include <filesystem>

#include <gtest/gtest.h>

#include "sim/building_generator.h"
#include "sim/ground_truth.h"
#include "sim/renderer.h"
#include "eval/recon/cloud.h"

namespace predrecon::recon {
namespace {

using Points = std::vector<Eigen::Vector3f>;

Points SampleTruth(const sim::Scene& scene) {
  auto renderer = sim::Renderer::Create(scene);
  EXPECT_TRUE(renderer.ok());
  sim::SurfaceSamplingOptions options;
  options.points_per_m2 = 400;
  options.seed = 7;
  auto cloud = sim::SampleExteriorSurface(*renderer, scene.target, options);
  EXPECT_TRUE(cloud.ok()) << cloud.status();
  return cloud.ok() ? cloud->points_m : Points();
}

// Exterior surface samples of box_house, 400 per square metre (computed once).
const Points& Truth() {
  static const Points* truth = [] {
    auto scene = sim::BuiltInScene("box_house");
    EXPECT_TRUE(scene.ok());
    return new Points(SampleTruth(*scene));
  }();
  return *truth;
}

// A plain 6 x 5 x 4 m box (no windows, no parapet), 400 samples per square metre.
const Points& PlainBoxTruth() {
  static const Points* truth = [] {
    sim::TriangleMesh box;
    for (int i = 0; i < 8; ++i) box.vertices_m.emplace_back(i & 1 ? 3.0 : -3.0, i & 2 ? 2.5 : -2.5, i & 4 ? 4.0 : 0.0);
    const int faces[12][3] = {{0, 2, 1}, {1, 2, 3}, {4, 5, 6}, {5, 7, 6}, {0, 1, 4}, {1, 5, 4},
                              {2, 6, 3}, {3, 6, 7}, {0, 4, 2}, {2, 4, 6}, {1, 3, 5}, {3, 7, 5}};
    for (const auto& f : faces) box.AddTriangle(f[0], f[1], f[2], 0);
    sim::SurfaceSamplingOptions options;
    options.points_per_m2 = 400;
    auto cloud = sim::SampleSurface(box, options);
    EXPECT_TRUE(cloud.ok()) << cloud.status();
    return new Points(cloud->points_m);
  }();
  return *truth;
}

Points Shifted(const Points& points, const Eigen::Vector3f& shift) {
  Points out = points;
  for (Eigen::Vector3f& p : out) p += shift;
  return out;
}

TEST(ReconMetricsTest, DefaultsAreThePapersAndValidate) {
  MetricsOptions o;
  EXPECT_TRUE(o.Validate().ok());
  EXPECT_DOUBLE_EQ(o.voxel_m, 0.05);
  EXPECT_DOUBLE_EQ(o.threshold_m, 0.1);
  o.threshold_m = 0;
  EXPECT_EQ(o.Validate().code(), absl::StatusCode::kInvalidArgument);
  o = MetricsOptions();
  o.icp_iterations = -1;
  EXPECT_EQ(o.Validate().code(), absl::StatusCode::kInvalidArgument);
  o = MetricsOptions();
  o.icp_max_correspondence_m = 0;
  EXPECT_EQ(o.Validate().code(), absl::StatusCode::kInvalidArgument);
}

TEST(ReconMetricsTest, TruthAgainstItselfScoresOneHundredPercent) {
  ASSERT_GT(Truth().size(), 10000u);
  auto ev = EvaluateReconstruction(Truth(), Truth());
  ASSERT_TRUE(ev.ok()) << ev.status();
  EXPECT_DOUBLE_EQ(ev->precision, 1.0);
  EXPECT_DOUBLE_EQ(ev->recall, 1.0);
  EXPECT_DOUBLE_EQ(ev->f_score, 1.0);
  EXPECT_LT(ev->icp_translation_m, 1e-4);
  EXPECT_EQ(ev->reconstruction_error_m.size(), ev->reconstruction_m.size());
  EXPECT_EQ(ev->truth_error_m.size(), ev->truth_m.size());
}

TEST(ReconMetricsTest, ShiftedByTwentyCentimetresScoresAboutZeroWithoutIcp) {
  // 0.2 m along every axis: each face of a plain box lies 0.2 m (twice the
  // threshold) from its copy.
  MetricsOptions o;
  o.icp_iterations = 0;
  const Eigen::Vector3f shift(0.2f, 0.2f, 0.2f);
  auto box = EvaluateReconstruction(Shifted(PlainBoxTruth(), shift), PlainBoxTruth(), o);
  ASSERT_TRUE(box.ok()) << box.status();
  EXPECT_LT(box->precision, 0.06);  // what remains lies along the box's edges
  EXPECT_LT(box->recall, 0.06);
  EXPECT_LT(box->f_score, 0.06);
  EXPECT_EQ(box->icp_iterations_run, 0);
  // box_house keeps some: its windows sit 0.13 m deep and its parapet is
  // 0.2 m thick, so parts of the shifted walls land on other faces.
  auto house = EvaluateReconstruction(Shifted(Truth(), shift), Truth(), o);
  ASSERT_TRUE(house.ok());
  EXPECT_LT(house->f_score, 0.25);
  std::printf("[ figures  ] shifted 0.2 m per axis, no ICP: plain box F %.3f, box_house F %.3f\n", box->f_score,
              house->f_score);
  // Within the threshold it is all still there.
  auto near = EvaluateReconstruction(Shifted(PlainBoxTruth(), Eigen::Vector3f(0.05f, 0.0f, 0.0f)), PlainBoxTruth(), o);
  ASSERT_TRUE(near.ok());
  EXPECT_GT(near->f_score, 0.99);
}

TEST(ReconMetricsTest, IcpWithinItsReachRecoversAShift) {
  const Eigen::Vector3f shift(0.15f, -0.1f, 0.12f);
  MetricsOptions off;
  off.icp_iterations = 0;
  auto unaligned = EvaluateReconstruction(Shifted(Truth(), shift), Truth(), off);
  ASSERT_TRUE(unaligned.ok());
  EXPECT_LT(unaligned->f_score, 0.5);
  MetricsOptions on;
  on.icp_iterations = 50;
  on.icp_max_correspondence_m = 0.4;
  on.icp_max_translation_m = 0.5;
  auto aligned = EvaluateReconstruction(Shifted(Truth(), shift), Truth(), on);
  ASSERT_TRUE(aligned.ok());
  EXPECT_GT(aligned->f_score, 0.97);
  EXPECT_NEAR(aligned->icp_translation_m, shift.norm(), 0.03);
  EXPECT_FALSE(aligned->icp_rejected);
  EXPECT_NEAR(aligned->f_score_unrefined, unaligned->f_score, 1e-9);
  std::printf("[ figures  ] ICP: %d iterations, moved %.3f m (shift %.3f m), F %.3f -> %.3f\n",
              aligned->icp_iterations_run, aligned->icp_translation_m, shift.norm(), unaligned->f_score,
              aligned->f_score);
  // A motion beyond the bounds is rejected: the poses stay.
  MetricsOptions tight = on;
  tight.icp_max_translation_m = 0.1;
  auto rejected = EvaluateReconstruction(Shifted(Truth(), shift), Truth(), tight);
  ASSERT_TRUE(rejected.ok());
  EXPECT_TRUE(rejected->icp_rejected);
  EXPECT_NEAR(rejected->f_score, unaligned->f_score, 1e-9);
  EXPECT_TRUE(rejected->T_truth_recon.isApprox(Eigen::Isometry3d::Identity()));
  // Bounded: never more than the iterations asked for.
  on.icp_iterations = 2;
  auto bounded = EvaluateReconstruction(Shifted(Truth(), shift), Truth(), on);
  ASSERT_TRUE(bounded.ok());
  EXPECT_EQ(bounded->icp_iterations_run, 2);
}

TEST(ReconMetricsTest, PartialAndEmptyReconstructions) {
  Points half;
  for (const Eigen::Vector3f& p : Truth()) {
    if (p.x() < 0) half.push_back(p);
  }
  MetricsOptions o;
  o.icp_iterations = 0;
  auto ev = EvaluateReconstruction(half, Truth(), o);
  ASSERT_TRUE(ev.ok());
  EXPECT_DOUBLE_EQ(ev->precision, 1.0);
  EXPECT_NEAR(ev->recall, 0.5, 0.12);
  EXPECT_NEAR(ev->f_score, 2 * ev->recall / (1 + ev->recall), 1e-9);

  auto empty = EvaluateReconstruction({}, Truth(), o);
  ASSERT_TRUE(empty.ok());
  EXPECT_EQ(empty->precision, 0.0);
  EXPECT_EQ(empty->recall, 0.0);
  EXPECT_EQ(empty->f_score, 0.0);
  EXPECT_EQ(EvaluateReconstruction(Truth(), {}, o).status().code(), absl::StatusCode::kInvalidArgument);
}

TEST(ReconMetricsTest, GroundAndFarPointsAreCroppedAway) {
  Points with_ground = Truth();
  for (float x = -8; x <= 8; x += 0.05f)
    for (float y = -8; y <= 8; y += 0.05f) with_ground.emplace_back(x, y, 0.01f);  // the ground plane
  with_ground.emplace_back(40.0f, 0.0f, 3.0f);                                       // far away
  auto ev = EvaluateReconstruction(with_ground, Truth());
  ASSERT_TRUE(ev.ok());
  EXPECT_GT(ev->precision, 0.995);
  EXPECT_GT(ev->reconstruction_points_cropped, 100000);
  MetricsOptions no_crop;
  no_crop.crop_margin_m = -1;
  no_crop.icp_iterations = 0;
  auto uncropped = EvaluateReconstruction(with_ground, Truth(), no_crop);
  ASSERT_TRUE(uncropped.ok());
  EXPECT_LT(uncropped->precision, 0.5);
}

TEST(ReconCloudTest, VoxelDownsampleKeepsOneCentroidPerVoxel) {
  ColoredCloud c;
  c.points_m = {{0.01f, 0.01f, 0.01f}, {0.03f, 0.03f, 0.03f}, {0.07f, 0.0f, 0.0f}};
  c.colors = {Rgb{0, 0, 0}, Rgb{100, 200, 50}, Rgb{9, 9, 9}};
  const ColoredCloud d = VoxelDownsample(c, 0.05);
  ASSERT_EQ(d.size(), 2u);
  EXPECT_TRUE(d.points_m[0].isApprox(Eigen::Vector3f(0.02f, 0.02f, 0.02f)));
  EXPECT_EQ(d.colors[0], (Rgb{50, 100, 25}));
  EXPECT_TRUE(d.points_m[1].isApprox(Eigen::Vector3f(0.07f, 0.0f, 0.0f)));
}

TEST(ReconCloudTest, StatisticalOutlierRemovalDropsAStrayPoint) {
  Points grid;
  for (int i = 0; i < 40; ++i)
    for (int j = 0; j < 40; ++j) grid.emplace_back(0.05f * i, 0.05f * j, 0.0f);
  grid.emplace_back(1.0f, 1.0f, 3.0f);
  const std::vector<bool> keep = StatisticalInliers(grid, 8, 2.0, 2);
  ASSERT_EQ(keep.size(), grid.size());
  EXPECT_FALSE(keep.back());
  int kept = 0;
  for (bool k : keep) kept += k;
  EXPECT_GE(kept, 1590);
}

TEST(ReconCloudTest, WritesPlyAndPictures) {
  MetricsOptions o;
  o.icp_iterations = 0;
  auto ev = EvaluateReconstruction(Shifted(Truth(), Eigen::Vector3f(0.05f, 0, 0)), Truth(), o);
  ASSERT_TRUE(ev.ok());
  const std::string dir = testing::TempDir() + "/recon_metrics_files";
  std::filesystem::create_directories(dir);
  ASSERT_TRUE(WriteErrorPly(dir + "/error.ply", *ev, 0.1).ok());
  ASSERT_TRUE(WriteErrorPng(dir + "/error.png", *ev, 0.1, 200).ok());
  EXPECT_GT(std::filesystem::file_size(dir + "/error.ply"), ev->reconstruction_m.size() * 15);
  EXPECT_GT(std::filesystem::file_size(dir + "/error.png"), 1000u);
  EXPECT_EQ(WriteErrorPly("/nonexistent/dir/error.ply", *ev, 0.1).code(), absl::StatusCode::kUnavailable);
  ColoredCloud bad;
  bad.points_m = {{0, 0, 0}};
  bad.colors = {Rgb{1, 2, 3}, Rgb{4, 5, 6}};
  EXPECT_EQ(WriteColoredPly(dir + "/bad.ply", bad).code(), absl::StatusCode::kInvalidArgument);
  EXPECT_EQ(ErrorColor(2.0), (Rgb{110, 0, 20}));
}

}  // namespace
}  // namespace predrecon::recon
