// The COLMAP text model: poses round-trip, the files parse back, bad files are reported.
#include "client/colmap.h"

#include <filesystem>
#include <fstream>

#include <gtest/gtest.h>

#include "core/camera.h"

namespace predrecon::client {
namespace {

std::string TempFolder(const std::string& name) {
  const std::string dir = ::testing::TempDir() + "/colmap_test_" + name;
  std::filesystem::remove_all(dir);
  return dir;
}

TEST(ColmapTest, FromPoseStoresWorldToCameraAndInvertsBack) {
  Pose4 pose;
  pose.position_m = {1.0, -2.0, 3.0};
  pose.yaw_rad = 0.7;
  const Eigen::Isometry3d T_W_C = CameraPoseInWorld(pose, 0.2);
  const ColmapImage im = ColmapImage::FromPose(7, 1, "a.png", T_W_C);
  EXPECT_GE(im.q_C_W.w(), 0.0);
  EXPECT_NEAR(im.q_C_W.norm(), 1.0, 1e-12);
  // A world point maps to R X + t in the camera frame.
  const Eigen::Vector3d X(4.0, 1.0, 2.0);
  const Eigen::Vector3d expected = T_W_C.inverse() * X;
  EXPECT_LT((im.q_C_W.toRotationMatrix() * X + im.t_C_W - expected).norm(), 1e-9);
  EXPECT_LT((im.T_W_C().matrix() - T_W_C.matrix()).norm(), 1e-9);
  // The camera centre is -R^T t.
  EXPECT_LT((-(im.q_C_W.toRotationMatrix().transpose() * im.t_C_W) - pose.position_m).norm(), 1e-9);
}

TEST(ColmapTest, WritesAndReadsBackCamerasAndImages) {
  const std::string dir = TempFolder("roundtrip");
  ColmapModel model;
  const PinholeCamera camera = PinholeCamera::FromFov(640, 360, 80 * M_PI / 180, 60 * M_PI / 180, 0.25, 11);
  model.cameras.push_back(PinholeColmapCamera(1, camera));
  for (int i = 0; i < 5; ++i) {
    Pose4 pose;
    pose.position_m = {0.5 * i, -3.0 + i, 2.0};
    pose.yaw_rad = -2.0 + i;
    model.images.push_back(ColmapImage::FromPose(i + 1, 1, "00000" + std::to_string(i + 1) + ".png",
                                                 CameraPoseInWorld(pose)));
  }
  ASSERT_TRUE(WriteColmapText(dir, model).ok());
  EXPECT_TRUE(std::filesystem::exists(dir + "/points3D.txt"));
  auto back = ReadColmapText(dir);
  ASSERT_TRUE(back.ok()) << back.status();
  ASSERT_EQ(back->cameras.size(), 1u);
  EXPECT_EQ(back->cameras[0].model, "PINHOLE");
  EXPECT_EQ(back->cameras[0].width_px, 640);
  ASSERT_EQ(back->cameras[0].params.size(), 4u);
  EXPECT_NEAR(back->cameras[0].params[0], camera.fx, 1e-6);
  EXPECT_NEAR(back->cameras[0].params[3], camera.cy, 1e-6);
  ASSERT_EQ(back->images.size(), 5u);
  for (int i = 0; i < 5; ++i) {
    EXPECT_EQ(back->images[i].image_id, static_cast<uint32_t>(i + 1));
    EXPECT_EQ(back->images[i].name, model.images[i].name);
    EXPECT_LT((back->images[i].T_W_C().matrix() - model.images[i].T_W_C().matrix()).norm(), 1e-8);
  }
}

TEST(ColmapTest, ReportsMissingAndMalformedFiles) {
  EXPECT_EQ(ReadColmapText(TempFolder("missing")).status().code(), absl::StatusCode::kNotFound);
  const std::string dir = TempFolder("bad");
  std::filesystem::create_directories(dir);
  std::ofstream(dir + "/cameras.txt") << "1 PINHOLE 640 360 500 500 320\n";
  std::ofstream(dir + "/images.txt") << "";
  auto model = ReadColmapText(dir);
  EXPECT_EQ(model.status().code(), absl::StatusCode::kDataLoss);
  EXPECT_NE(model.status().message().find("cameras.txt:1"), std::string::npos) << model.status();
  std::ofstream(dir + "/cameras.txt") << "1 PINHOLE 640 360 500 500 320 180\n";
  std::ofstream(dir + "/images.txt") << "# header\n1 1 0 0 0 0 0 0 1\n";
  model = ReadColmapText(dir);
  EXPECT_EQ(model.status().code(), absl::StatusCode::kDataLoss);
  EXPECT_NE(model.status().message().find("images.txt:2"), std::string::npos) << model.status();
}

}  // namespace
}  // namespace predrecon::client
