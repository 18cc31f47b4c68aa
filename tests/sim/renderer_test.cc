// Tests of sim/renderer.h against analytic scenes (planes at known poses),
// and of the colour camera's texture, range limits, noise and threading.
#include "sim/renderer.h"

#include <cmath>
#include <filesystem>
#include <set>

#include <gtest/gtest.h>

#include "sim/building_generator.h"
#include "sim/views.h"

namespace predrecon::sim {
namespace {

// A scene whose target is one large quad through `point` with unit normal
// `normal` (facing the camera), 400 m across.
Scene PlaneScene(const Eigen::Vector3d& point, const Eigen::Vector3d& normal) {
  const Eigen::Vector3d a = normal.unitOrthogonal();
  const Eigen::Vector3d b = normal.cross(a);
  TriangleMesh m;
  const double h = 200.0;
  m.vertices_m = {point - h * a - h * b, point + h * a - h * b, point + h * a + h * b, point - h * a + h * b};
  m.AddTriangle(0, 1, 2, MaterialId(Material::kWall));
  m.AddTriangle(0, 2, 3, MaterialId(Material::kWall));
  if (m.FaceNormal(0).dot(normal) < 0) {
    for (auto& t : m.triangles) std::swap(t[1], t[2]);
  }
  auto scene = MakeScene("plane", m);
  EXPECT_TRUE(scene.ok()) << scene.status();
  return *scene;
}

// Camera 100 m up (far from the ground) looking along +y.
Eigen::Isometry3d CameraLookingAlongY() {
  return LookAt(Eigen::Vector3d(0, 0, 100), Eigen::Vector3d(0, 1, 100));
}

TEST(RendererTest, FrontoParallelPlaneGivesExactDepthEverywhere) {
  const Renderer renderer = *Renderer::Create(PlaneScene({0, 5, 100}, {0, -1, 0}));
  PinholeCamera camera;  // 640 x 480, 11 m range
  auto frame = renderer.RenderDepth(camera, CameraLookingAlongY());
  ASSERT_TRUE(frame.ok()) << frame.status();
  ASSERT_EQ(frame->depth_m.size(), 640u * 480u);
  double worst = 0;
  for (float z : frame->depth_m) worst = std::max(worst, std::abs(z - 5.0));
  EXPECT_LT(worst, 1e-3);
  EXPECT_TRUE(frame->T_W_C.isApprox(CameraLookingAlongY()));
}

TEST(RendererTest, TiltedPlaneGivesAnalyticDepthAtPixels) {
  // Plane through (0, 6, 100), tilted 35 degrees about x, and 20 about z.
  const Eigen::Vector3d n =
      (Eigen::AngleAxisd(0.35, Eigen::Vector3d::UnitZ()) * Eigen::AngleAxisd(0.6, Eigen::Vector3d::UnitX()) *
       Eigen::Vector3d(0, -1, 0))
          .normalized();
  const Eigen::Vector3d p0(0, 6, 100);
  const Renderer renderer = *Renderer::Create(PlaneScene(p0, n));
  PinholeCamera camera;
  camera.max_range_m = 50;
  const Eigen::Isometry3d T_W_C = CameraLookingAlongY();
  auto frame = renderer.RenderDepth(camera, T_W_C);
  ASSERT_TRUE(frame.ok());
  for (const auto& [col, row] : std::vector<std::pair<int, int>>{{0, 0}, {639, 0}, {320, 240}, {17, 411}, {600, 470}}) {
    const Eigen::Vector3d d_W = T_W_C.linear() * camera.Ray(col + 0.5, row + 0.5);  // z_C = 1
    const double depth = n.dot(p0 - T_W_C.translation()) / n.dot(d_W);
    EXPECT_NEAR(frame->at(col, row), depth, 1e-3) << col << ", " << row;
  }
}

TEST(RendererTest, RangeLimitsGiveZero) {
  PinholeCamera camera;
  camera.width_px = 64;
  camera.height_px = 48;
  camera.fx = camera.fy = 50;
  camera.cx = 32;
  camera.cy = 24;
  const Renderer near = *Renderer::Create(PlaneScene({0, 0.2, 100}, {0, -1, 0}));
  const Renderer far = *Renderer::Create(PlaneScene({0, 20, 100}, {0, -1, 0}));
  for (const Renderer* r : {&near, &far}) {
    auto frame = r->RenderDepth(camera, CameraLookingAlongY());
    ASSERT_TRUE(frame.ok());
    for (float z : frame->depth_m) ASSERT_EQ(z, 0.0f);
  }
}

TEST(RendererTest, NoiseIsSeededAndScalesWithDepthSquared) {
  const Renderer renderer = *Renderer::Create(PlaneScene({0, 5, 100}, {0, -1, 0}));
  PinholeCamera camera;
  DepthNoise noise{0.002, 17};
  auto a = renderer.RenderDepth(camera, CameraLookingAlongY(), noise);
  auto b = renderer.RenderDepth(camera, CameraLookingAlongY(), noise);
  noise.seed = 18;
  auto c = renderer.RenderDepth(camera, CameraLookingAlongY(), noise);
  ASSERT_TRUE(a.ok() && b.ok() && c.ok());
  EXPECT_EQ(a->depth_m, b->depth_m);
  EXPECT_NE(a->depth_m, c->depth_m);
  double sum = 0, sum2 = 0;
  for (float z : a->depth_m) {
    sum += z - 5.0;
    sum2 += (z - 5.0) * (z - 5.0);
  }
  const double n = static_cast<double>(a->depth_m.size());
  const double mean = sum / n, sigma = std::sqrt(sum2 / n - mean * mean);
  EXPECT_NEAR(mean, 0.0, 1e-3);
  EXPECT_NEAR(sigma, 0.002 * 25.0, 0.002 * 25.0 * 0.05);
}

TEST(RendererTest, ColorIsTexturedAndSkyWhereNothingIsHit) {
  auto scene = BuiltInScene("palace");
  ASSERT_TRUE(scene.ok());
  const Renderer renderer = *Renderer::Create(*scene);
  const PinholeCamera camera = PinholeCamera::FromFov(320, 240, 1.4, 1.05, 0.25, 100.0);
  const Eigen::Vector3d eye(0, scene->target_bounds.min().y() - 8.0, 5.0);
  auto image = renderer.RenderColor(camera, LookAt(eye, Eigen::Vector3d(0, 0, 5)));
  ASSERT_TRUE(image.ok()) << image.status();
  ASSERT_EQ(image->rgb.size(), 320u * 240u * 3u);
  // Rich texture: many distinct colours and strong local gradients.
  std::set<uint32_t> colours;
  double gradient = 0;
  for (int r = 0; r < 240; ++r) {
    for (int c = 0; c + 1 < 320; ++c) {
      const uint8_t* p = image->at(c, r);
      colours.insert(p[0] << 16 | p[1] << 8 | p[2]);
      gradient += std::abs(int(p[1]) - int(image->at(c + 1, r)[1]));
    }
  }
  EXPECT_GT(colours.size(), 1000u);
  EXPECT_GT(gradient / (240.0 * 319.0), 4.0);
  // Looking straight up: sky only, bluer than it is red.
  auto sky = renderer.RenderColor(camera, LookAt(Eigen::Vector3d(0, 0, 100), Eigen::Vector3d(0, 0, 200)));
  ASSERT_TRUE(sky.ok());
  const uint8_t* s = sky->at(160, 120);
  EXPECT_GT(s[2], s[0]);
  EXPECT_EQ(sky->at(10, 10)[2], sky->at(11, 10)[2]);
}

TEST(RendererTest, SameImagesWithOneOrManyThreads) {
  auto scene = BuiltInScene("village_house");
  ASSERT_TRUE(scene.ok());
  RendererOptions one;
  one.num_threads = 1;
  RendererOptions four;
  four.num_threads = 4;
  const Renderer a = *Renderer::Create(*scene, one);
  const Renderer b = *Renderer::Create(*scene, four);
  const PinholeCamera camera = PinholeCamera::FromFov(203, 101, 1.4, 1.0, 0.25, 30.0);  // not a tile multiple
  const auto views = OverviewViews(scene->target_bounds, camera);
  EXPECT_EQ(a.RenderColor(camera, views[2].T_W_C)->rgb, b.RenderColor(camera, views[2].T_W_C)->rgb);
  auto da = a.RenderDepth(camera, views[2].T_W_C, {0.001, 3});
  auto db = b.RenderDepth(camera, views[2].T_W_C, {0.001, 3});
  EXPECT_EQ(da->depth_m, db->depth_m);
  EXPECT_GT(std::count_if(da->depth_m.begin(), da->depth_m.end(), [](float z) { return z > 0; }), 1000);
}

TEST(RendererTest, RaycastReportsDistanceNormalAndMaterial) {
  auto scene = BuiltInScene("box_house");
  ASSERT_TRUE(scene.ok());
  const Renderer renderer = *Renderer::Create(*scene);
  const double front_y = scene->target_bounds.min().y();
  // Towards the front wall between windows, from 10 m away, unnormalised direction.
  auto hit = renderer.Raycast(Eigen::Vector3d(0.05, front_y - 10.0, 0.3), Eigen::Vector3d(0, 3, 0), 50.0);
  ASSERT_TRUE(hit.has_value());
  EXPECT_FALSE(hit->is_ground);
  EXPECT_FALSE(hit->back_face);
  EXPECT_TRUE(hit->normal_W.isApprox(Eigen::Vector3d(0, -1, 0), 1e-6));
  EXPECT_NEAR(hit->point_W.y(), front_y, 0.2);
  EXPECT_NEAR(hit->distance_m, hit->point_W.y() - (front_y - 10.0), 1e-4);
  // Down onto the ground.
  auto ground = renderer.Raycast(Eigen::Vector3d(30, 30, 5), Eigen::Vector3d(0, 0, -1), 50.0);
  ASSERT_TRUE(ground.has_value());
  EXPECT_TRUE(ground->is_ground);
  EXPECT_EQ(ground->material_id, MaterialId(Material::kGround));
  EXPECT_NEAR(ground->distance_m, 5.0, 1e-5);
  // Too short, away from everything, and degenerate input.
  EXPECT_FALSE(renderer.Raycast(Eigen::Vector3d(30, 30, 5), Eigen::Vector3d(0, 0, -1), 4.0).has_value());
  EXPECT_FALSE(renderer.Raycast(Eigen::Vector3d(30, 30, 5), Eigen::Vector3d(0, 0, 1), 100.0).has_value());
  EXPECT_FALSE(renderer.Raycast(Eigen::Vector3d(30, 30, 5), Eigen::Vector3d::Zero(), 100.0).has_value());
}

TEST(RendererTest, RejectsBadCamerasAndWritesPng) {
  auto scene = BuiltInScene("box_house");
  const Renderer renderer = *Renderer::Create(*scene);
  PinholeCamera bad;
  bad.fx = 0;
  EXPECT_EQ(renderer.RenderDepth(bad, Eigen::Isometry3d::Identity()).status().code(),
            absl::StatusCode::kInvalidArgument);
  bad = PinholeCamera();
  bad.max_range_m = 0.1;
  EXPECT_EQ(renderer.RenderColor(bad, Eigen::Isometry3d::Identity()).status().code(),
            absl::StatusCode::kInvalidArgument);
  Eigen::Isometry3d skew = Eigen::Isometry3d::Identity();
  skew.linear()(0, 1) = 0.5;
  EXPECT_FALSE(renderer.RenderDepth(PinholeCamera(), skew).ok());

  const PinholeCamera small = PinholeCamera::FromFov(64, 48, 1.4, 1.05, 0.25, 30.0);
  const auto views = OverviewViews(scene->target_bounds, small);
  auto image = renderer.RenderColor(small, views[0].T_W_C);
  ASSERT_TRUE(image.ok());
  const std::string path = ::testing::TempDir() + "/view.png";
  ASSERT_TRUE(WritePng(path, *image).ok());
  EXPECT_GT(std::filesystem::file_size(path), 100u);
  auto depth = renderer.RenderDepth(small, views[0].T_W_C);
  ASSERT_TRUE(WriteDepthPng(::testing::TempDir() + "/depth.png", *depth).ok());
  EXPECT_EQ(WritePng(path, ColorImage()).code(), absl::StatusCode::kInvalidArgument);
  EXPECT_EQ(WritePng("/nonexistent_dir/x.png", *image).code(), absl::StatusCode::kUnavailable);
}

TEST(RendererTest, MovedRendererStillWorks) {
  auto scene = BuiltInScene("box_house");
  auto created = Renderer::Create(*scene);
  ASSERT_TRUE(created.ok());
  Renderer moved = std::move(*created);
  EXPECT_TRUE(moved.Raycast(Eigen::Vector3d(30, 30, 5), Eigen::Vector3d(0, 0, -1), 50.0).has_value());
}

}  // namespace
}  // namespace predrecon::sim
